#!/usr/bin/env bash
# GPU check: the test suite on CUDA, then the speed benchmark on CUDA, in about 5 minutes.
#
#   OUT=/some/dir bash experiments/speed/gpu_check.sh      (from the repository root)
#
# Writes $OUT/pytest_cuda.log, $OUT/bench_cuda.log, $OUT/speed_cuda.json and $OUT/fitness_cuda.log
# (case 3's fleet fitness at 10^5 and 10^6 paths: on CUDA the cost runs through torch, the fused
# CPU kernel never on its way); OUT defaults to
# ./gpu_check_out. Exits non-zero if CUDA is missing, the tests fail or the benchmark fails.
set -u
OUT="${OUT:-gpu_check_out}"
PY="${PYTHON:-python}"
mkdir -p "$OUT"
# the checkout's own torchiso, also where it is not installed (copied to a bare GPU machine)
export PYTHONPATH="${PYTHONPATH:+$PYTHONPATH:}$(pwd)"

if ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)"; then
    echo "CUDA is not available to $PY; nothing checked" | tee "$OUT/gpu_check.log"
    exit 3
fi
"$PY" -c "import torch; print(torch.__version__, torch.cuda.get_device_name(0))" \
    | tee "$OUT/gpu_check.log"
nvidia-smi > "$OUT/nvidia-smi.txt" 2>&1 || true

status=0
# 1. the suite on CUDA (the slow default-plan tests included), at most 150 s
TORCHISO_DEVICE=cuda timeout -k 10 150 "$PY" -m pytest tests -q -x -p no:cacheprovider \
    > "$OUT/pytest_cuda.log" 2>&1
rc=$?
tail -n 3 "$OUT/pytest_cuda.log" | tee -a "$OUT/gpu_check.log"
echo "pytest on cuda: rc=$rc" | tee -a "$OUT/gpu_check.log"
[ "$rc" -eq 0 ] || status=1

# 2. the benchmark on CUDA, quick sizes, at most 130 s
timeout -k 10 130 "$PY" experiments/speed/run.py --device cuda --quick \
    --out "$OUT/speed_cuda.json" > "$OUT/bench_cuda.log" 2>&1
rc=$?
tail -n 8 "$OUT/bench_cuda.log" | tee -a "$OUT/gpu_check.log"
echo "speed/run.py on cuda: rc=$rc" | tee -a "$OUT/gpu_check.log"
[ "$rc" -eq 0 ] || status=1

# 3. the fleet fitness on CUDA at 10^5 and 10^6 paths, float32 and float64, at most 90 s
: > "$OUT/fitness_cuda.log"
for paths in 100000 1000000; do
    for dtype in float32 float64; do
        timeout -k 10 45 "$PY" experiments/speed/cost.py --device cuda --case 3 --paths "$paths" --dtype "$dtype" \
            >> "$OUT/fitness_cuda.log" 2>&1
        rc=$?
        [ "$rc" -eq 0 ] || status=1
    done
done
grep -E "device=|fleet_fitness" "$OUT/fitness_cuda.log" | tee -a "$OUT/gpu_check.log"
echo "speed/cost.py fleet_fitness on cuda: status=$status" | tee -a "$OUT/gpu_check.log"
exit $status
