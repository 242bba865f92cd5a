#!/usr/bin/env bash
# What ran on the GPU machine (device tool; Python 3.12, jax with CUDA, no registry access).
# Wheels for what that machine lacks travel in .whl/ (equinox, jaxtyping, wadler_lindig, pyroomacoustics,
# soundfile, cffi, pycparser). Outputs go to $OUT.
set -u
mkdir -p /tmp/site && pip install --no-index --no-deps --target /tmp/site .whl/*.whl >/dev/null 2>&1
export PYTHONPATH=/tmp/site:$PWD XLA_PYTHON_CLIENT_PREALLOCATE=false
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python -c "import jax, flax, optax; print('jax', jax.__version__, 'flax', flax.__version__, 'optax', optax.__version__, jax.devices())"
python - <<'PY'
import jax, numpy as np
from armear_jax.mask_net import MaskNetConfig, init_mask_net, lstm_layers
for bidir in (True, False):
    c = MaskNetConfig(hidden=256, bidirectional=bidir)
    w = init_mask_net(c, jax.random.PRNGKey(0))["params"]["lstm"]
    x = jax.random.normal(jax.random.PRNGKey(1), (4, 50, 257))
    a = lstm_layers(w, x, MaskNetConfig(hidden=256, bidirectional=bidir, backend="cudnn"))
    b = lstm_layers(w, x, MaskNetConfig(hidden=256, bidirectional=bidir, backend="scan"))
    print("cudnn vs scan, bidirectional", bidir, "max |diff|", float(np.abs(a - b).max()))
PY
# PART=bench runs the checks and benchmarks, PART=train the training, PART=pose bench_pose (expected, sinr), PART=streaming the streaming chain alone
# (bench_streaming: one stream, then batches of 1, 16, 64, 256); unset runs bench and train (over 10 minutes).
PART=${PART:-all}
if [ "$PART" = bench ] || [ "$PART" = all ]; then
# Each writes benchmarks/results/<name>_gpu_h100.json's schema (commit, device, versions; `benchmarks.record`);
# copy them into benchmarks/results/ and run `python -m benchmarks.tables` to update the READMEs.
timeout 150 python -m benchmarks.bench_room --batch 256 --json "$OUT/room_gpu_h100.json" 2>&1 | grep -v warp | tail -20
timeout 220 python -m benchmarks.bench_masker --json "$OUT/masker_gpu_h100.json" 2>&1 | tail -8
timeout 220 python -m benchmarks.bench_core --repeats 10 --batch 256 --json "$OUT/core_gpu_h100.json" 2>&1 | tail -20
fi
if [ "$PART" = streaming ]; then
# benchmarks/results/streaming_gpu_h100.json's schema; on an H200 name the copy streaming_gpu_h200.json instead.
timeout 540 python -m benchmarks.bench_streaming --repeats 3 --batch 1 16 64 256 \
  --json "$OUT/streaming_gpu_h100.json" 2>&1 | tail -40
fi
if [ "$PART" = pose ]; then
# benchmarks/results/pose_gpu_h100.json's schema: the expected-SDR search and the SINR proxy's, no rendered rows
timeout 540 python -m benchmarks.bench_pose --objectives expected sinr --no-rendered \
  --json "$OUT/pose_gpu_h100.json" 2>&1 | tail -30
fi
if [ "$PART" = train ] || [ "$PART" = all ]; then
python -m training.main --config small --workdir "$OUT/small" --time-limit "${TRAIN_SECONDS:-180}" \
  --set num_steps="${TRAIN_STEPS:-3000}" 2>&1 | tr '\r' '\n' | grep -v '^\[#' | tail -22
rm -f "$OUT/small/checkpoint.msgpack"
fi
