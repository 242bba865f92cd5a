"""Whisper base on the clean embedded speech, per voice: the floor under every WER the studies report."""
