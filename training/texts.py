"""The texts the embedded speech set speaks, each assigned to one split by construction.

Three sources: the Harvard sentences of IEEE (1969) lists 1-4; everyday sentences written for this project;
and spoken commands to an industrial robot (the paper's use case) drawn from a small grammar with a fixed seed.
`corpus()` returns ``(kind, split, text)`` rows: every text appears once, so no text can cross splits, and
`armear_jax.splits.check_speech` verifies it on the files. No text holds a digit: Whisper writes numbers as
digits, which a word-level WER would count as errors that are not the enhancement's.
"""

from __future__ import annotations

import itertools

import numpy as np

HARVARD = [
    # list 1
    "The birch canoe slid on the smooth planks.", "Glue the sheet to the dark blue background.",
    "It's easy to tell the depth of a well.", "These days a chicken leg is a rare dish.",
    "Rice is often served in round bowls.", "The juice of lemons makes fine punch.",
    "The box was thrown beside the parked truck.", "The hogs were fed chopped corn and garbage.",
    "Four hours of steady work faced us.", "A large size in stockings is hard to sell.",
    # list 2
    "The boy was there when the sun rose.", "A rod is used to catch pink salmon.",
    "The source of the huge river is the clear spring.", "Kick the ball straight and follow through.",
    "Help the woman get back to her feet.", "A pot of tea helps to pass the evening.",
    "Smoky fires lack flame and heat.", "The soft cushion broke the man's fall.",
    "The salt breeze came across from the sea.", "The girl at the booth sold fifty bonds.",
    # list 3
    "The small pup gnawed a hole in the sock.", "The fish twisted and turned on the bent hook.",
    "Press the pants and sew a button on the vest.", "The swan dive was far short of perfect.",
    "The beauty of the view stunned the young boy.", "Two blue fish swam in the tank.",
    "Her purse was full of useless trash.", "The colt reared and threw the tall rider.",
    "It snowed, rained, and hailed the same morning.", "Read verse out loud for pleasure.",
    # list 4
    "Hoist the load to your left shoulder.", "Take the winding path to reach the lake.",
    "Note closely the size of the gas tank.", "Wipe the grease off his dirty face.",
    "Mend the coat before you go out.", "The wrist was badly strained and hung limp.",
    "The stray cat gave birth to kittens.", "The young girl gave no clear response.",
    "The meal was cooked before the bell rang.", "What joy there is in living.",
]

EVERYDAY = [
    "The morning train was late again because of the snow.", "She keeps her old letters in a wooden chest.",
    "We walked along the river until the lights came on.", "The baker opens his shop before the sun is up.",
    "A cold wind blew through the open window.", "He painted the fence a pale shade of green.",
    "The children laughed at the clown in the park.", "Please close the gate when you leave the field.",
    "The library is quiet on a rainy afternoon.", "My brother lost his keys on the way home.",
    "The soup needs a little more salt and pepper.", "They planted roses along the garden wall.",
    "The pilot waited for a clear signal from the tower.", "An old map hung above the kitchen table.",
    "The market sells fresh fish every Friday.", "Our neighbour fixed the roof after the storm.",
    "The doctor asked him to rest for a week.", "A flock of geese flew low over the lake.",
    "The museum closes early on public holidays.", "She tied the ribbon into a neat bow.",
    "The candle burned down while we talked.", "Thick fog covered the harbour at dawn.",
    "The teacher wrote the answer on the board.", "He carried the heavy bag up the stairs.",
    "The coffee was too hot to drink at once.", "A small boat drifted toward the shore.",
    "The printer ran out of paper in the middle of the report.", "We could hear thunder far beyond the hills.",
    "The farmer sold his apples at the village fair.", "Her bicycle has a bell and a basket.",
    "The judge listened carefully to both sides.", "A bright star appeared above the mountain.",
    "The paint on the door is still wet.", "They moved to a larger house near the coast.",
    "The waiter brought bread and a jug of water.", "An owl called softly from the dark woods.",
    "The engineer checked every valve twice.", "The path was covered with fallen leaves.",
    "He forgot to water the plants last week.", "The choir sang in the great stone hall.",
    "The parcel arrived torn and wet.", "A warm meal is welcome after a long day.",
    "The radio played an old song about the sea.", "She found a silver coin under the sofa.",
    "The bridge was closed for repairs all summer.", "Our team won the match in the final minute.",
    "The glass vase shattered on the tiled floor.", "Dark clouds gathered over the quiet town.",
    "The nurse smiled and handed him a blanket.", "The lamp flickered and then went out.",
    "A thin layer of ice formed on the pond.", "He read the letter twice before he answered.",
    "The tourists took pictures of the old castle.", "Fresh bread smells best early in the day.",
    "The clock in the hall struck midnight.", "She poured the milk into a blue jug.",
    "The road turns sharply after the church.", "The hikers rested beside a mountain stream.",
    "A gentle rain fell on the dusty fields.", "The actor forgot his lines on the first night.",
]

_VERBS = ["pick up", "move", "lift", "bring me", "push", "carry", "inspect", "hold", "grab", "lower", "rotate",
          "clean", "scan", "weigh", "pack", "sort", "check", "paint", "fasten", "release"]
_COLOURS = ["red", "blue", "green", "yellow", "black", "white", "grey", "orange", "small", "large", "heavy",
            "empty", "broken", "new", "metal", "plastic", "wooden", "long", "short", "spare"]
_OBJECTS = ["box", "crate", "panel", "bracket", "pipe", "valve", "gear", "bolt", "tray", "cable", "sensor",
            "housing", "frame", "motor", "bottle", "bucket", "cover", "drum", "spring", "shaft", "wheel",
            "filter", "hose", "clamp", "ring", "plate", "bar", "can", "lid", "part"]
_PLACES = ["on the left table", "to the conveyor", "onto the pallet", "into the blue bin", "next to the door",
           "near the charging station", "on the top shelf", "to the loading dock", "onto the cart",
           "by the window", "under the bench", "to the quality lab", "into the red bin", "beside the press",
           "on the workbench", "behind the machine", "to the second station", "onto the scale",
           "into the storage rack", "over the fence"]
_PREFIX = ["", "", "", "Robot, ", "Please ", "Now ", "Carefully ", "Quickly ", "Slowly ", "Okay robot, "]
_SUFFIX = ["", "", "", " and wait", " right now", " please", " and then stop", " for me", " when you are ready",
           " and report back"]
_SHORT = ["Stop the conveyor belt.", "Open the gripper.", "Close the gripper.", "Return to the home position.",
          "Turn toward me.", "Pause the current task.", "Resume the inspection cycle.", "Go to the charging station.",
          "Switch off the vacuum pump.", "Follow me to the loading dock.", "Shut down the line for maintenance.",
          "Slow down, there is a person in the cell.", "Move back and wait for my signal.",
          "Close the safety door before you start.", "Report the status of the paint robot.",
          "Raise the arm a little higher.", "Hold still while I check the cable.", "Start the welding sequence.",
          "Cancel the last command.", "Look at the screen on your right."]


def commands(count: int, seed: int = 0) -> list[str]:
    """`count` distinct commands from the grammar (``prefix verb the adjective object place suffix.``)."""
    rng = np.random.default_rng(seed)
    found: dict[str, None] = {}
    while len(found) < count:
        prefix, suffix = _PREFIX[rng.integers(len(_PREFIX))], _SUFFIX[rng.integers(len(_SUFFIX))]
        verb, colour = _VERBS[rng.integers(len(_VERBS))], _COLOURS[rng.integers(len(_COLOURS))]
        obj, place = _OBJECTS[rng.integers(len(_OBJECTS))], _PLACES[rng.integers(len(_PLACES))]
        text = f"{prefix}{verb} the {colour} {obj} {place}{suffix}."
        found.setdefault(text[0].upper() + text[1:], None)
    return list(found)


def corpus(num_commands: int = 300) -> list[tuple[str, str, str]]:
    """Rows ``(kind, split, text)``; splits: Harvard lists 1-3 train, list 4 test; everyday sentences
    alternate train / validation / test / test; the short commands train; generated commands 60 % train,
    10 % validation, 30 % test. Each text once."""
    rows = [("harvard", "train" if i < 30 else "test", t) for i, t in enumerate(HARVARD)]
    cycle = itertools.cycle(["train", "validation", "test", "test"])
    rows += [("everyday", next(cycle), t) for t in EVERYDAY]
    rows += [("command", "train", t) for t in _SHORT]
    generated = commands(num_commands)
    cut_train, cut_val = int(0.6 * num_commands), int(0.7 * num_commands)
    rows += [("command", "train" if i < cut_train else "validation" if i < cut_val else "test", t)
             for i, t in enumerate(generated)]
    return rows
