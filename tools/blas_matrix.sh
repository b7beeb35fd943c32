#!/usr/bin/env bash
# Run the test suite (or the pytest arguments given) under several BLAS kernel / thread / hash-seed
# configurations, one after another (the ROS tests are timing-sensitive: never two suites at once),
# and print a summary: configuration, kernel actually in use, pytest result line.
#
#   bash tools/blas_matrix.sh                        # whole suite, every configuration
#   bash tools/blas_matrix.sh test/core/test_analysis.py  # a subset (any pytest arguments)
#   CONFIGS="default core=Haswell" bash tools/blas_matrix.sh -x   # a subset of configurations
#
# numpy and scipy each load their own scipy-openblas (libscipy_openblas64_ in numpy.libs,
# libscipy_openblas in scipy.libs), built with DYNAMIC_ARCH. Only their *symbols* carry the
# scipy_ prefix: the runtime kernel is still chosen by the plain OPENBLAS_CORETYPE variable
# (SCIPY_OPENBLAS_CORETYPE is ignored; verified with threadpoolctl's `architecture` field), and
# the thread count by OPENBLAS_NUM_THREADS. Names this CPU (AVX512) accepts and what they load:
# SkylakeX (the default here), Haswell, Sandybridge, Nehalem; Prescott / Core2 load "Katmai"
# (the generic SSE kernel set); an unknown name falls back to the detected kernel, so every run
# prints the kernel threadpoolctl reports and a mismatch is flagged.
# The machine may set OPENBLAS_CORETYPE itself: this script overrides it only for its own runs.
#
# Logs: $BLAS_MATRIX_LOGS (default /tmp/blas_matrix.<pid>), one file per configuration.
# Exit status: 0 when every configuration passed, 1 otherwise.
set -uo pipefail
cd "$(dirname "$0")/.."
py=.venv/bin/python
if [ ! -x "$py" ]; then
  echo "error: $py missing; run 'bash tools/run.sh test -q test/core/test_metrics.py' once to create .venv" >&2
  exit 2
fi
export PATH="$PWD/.venv/bin:$PATH"
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export MPLBACKEND=Agg

logs="${BLAS_MATRIX_LOGS:-/tmp/blas_matrix.$$}"
mkdir -p "$logs"
configs="${CONFIGS:-default threads=1 threads=2 core=Haswell core=Sandybridge core=Nehalem core=Prescott hash=0 hash=1 hash=random}"

# kernel name threadpoolctl reports for a configuration, e.g. "SkylakeX/2,SkylakeX/2" (numpy's, scipy's)
kernel() {
  env "$@" "$py" - <<'EOF' 2>/dev/null || echo "?"
import numpy, scipy.linalg  # load both OpenBLAS builds
from threadpoolctl import threadpool_info
print(",".join(f"{d.get('architecture')}/{d.get('num_threads')}" for d in threadpool_info()
               if d.get("internal_api") == "openblas"))
EOF
}

summary=()
status=0
for c in $configs; do
  vars=()
  want=""
  case "$c" in
    default) ;;
    threads=*) vars=("OPENBLAS_NUM_THREADS=${c#threads=}") ;;
    core=*) vars=("OPENBLAS_CORETYPE=${c#core=}"); want="${c#core=}" ;;
    hash=random) vars=("PYTHONHASHSEED=$(( (RANDOM << 15 | RANDOM) % 4294967295 ))") ;;
    hash=*) vars=("PYTHONHASHSEED=${c#hash=}") ;;
    *) echo "error: unknown configuration '$c'" >&2; exit 2 ;;
  esac
  # the default run keeps the environment as it is (a machine-set OPENBLAS_CORETYPE included)
  k="$(kernel "${vars[@]}")"
  note=""
  case "$want" in
    "") ;;
    Prescott|Core2|Penryn|Dunnington) [[ "$k" == Katmai/* ]] || note=" (kernel not switched!)" ;;
    *) [[ "$k" == "$want"/* ]] || note=" (kernel not switched!)" ;;
  esac
  log="$logs/${c//[=\/]/_}.log"
  echo "== $c: ${vars[*]:-(environment unchanged)} kernel=$k$note -> $log"
  env "${vars[@]}" nice -n 10 "$py" -m pytest -q -p no:cacheprovider "$@" >"$log" 2>&1
  rc=$?
  result="$(grep -E '^(=+ )?[0-9]+ (passed|failed|error|skipped)|(passed|failed|error).* in [0-9.]+s' "$log" | tail -1)"
  [ "$rc" -eq 0 ] || status=1
  summary+=("$(printf '%-14s rc=%d kernel=%-24s %s%s' "$c" "$rc" "$k" "$result" "$note")")
  grep -E '^(FAILED|ERROR) ' "$log" | sed 's/^/    /'
done
echo
echo "== summary (logs in $logs)"
printf '%s\n' "${summary[@]}"
exit $status
