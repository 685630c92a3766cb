#!/usr/bin/env bash
# `pip wheel .` makes a wheel that installs and works on a machine without the build tree: it is
# installed into a fresh virtual environment (no index: only the wheel and the system's NumPy),
# imported from an empty folder, and used to compile, trace and validate a mesh.
#   tests/python/wheel_test.sh VENV_PYTHON MESH WORKDIR
set -euo pipefail
python=$1 mesh=$2 work=$3
root=$(cd "$(dirname "$0")/../.." && pwd)
rm -rf "$work" && mkdir -p "$work/wheel" "$work/empty"
# The same build folder as `pip install .` (pyproject.toml), so this rebuilds nothing new.
(cd "$root" && "$python" -m pip wheel -q --disable-pip-version-check --no-build-isolation --no-deps . -w "$work/wheel")
wheel=$(ls "$work"/wheel/qbvh16-*.whl)
/usr/bin/python3 -m venv --system-site-packages "$work/venv"
"$work/venv/bin/python" -m pip install -q --disable-pip-version-check --no-index --no-deps "$wheel"
# Nothing of the build tree may be needed: no run path into it, no file read from it.
module=$(cd "$work/empty" && "$work/venv/bin/python" -c "import qbvh16._core as c; print(c.__file__)")
case "$module" in "$work/venv/"*) ;; *) echo "wheel_test: qbvh16._core came from $module" >&2; exit 1 ;; esac
if readelf -d "$module" | grep -E "R(UN)?PATH" | grep -q "$root"; then
  echo "wheel_test: $module has a run path into the build tree" >&2; exit 1
fi
cd "$work/empty"
"$work/venv/bin/python" - "$mesh" <<'PY'
import sys
import numpy as np
import qbvh16, qbvh16_reader
data, stats = qbvh16.compile(sys.argv[1])
scene = qbvh16.Scene.from_bytes(data)
lo, hi = (np.array(b) for b in scene.bounds)
centre = (lo + hi) / 2
hits = scene.intersect(centre + np.array([0, 0, 4 * (hi - lo).max()]), [0, 0, -1])
assert hits["prim"][0] != qbvh16.INVALID_ID, "a ray from above the centre hit nothing"
assert qbvh16.validate(data)["valid"]
assert qbvh16_reader.read(data).triangle_count == stats["triangles"]
print(f"wheel_test: {stats['triangles']} triangles compiled, traced and validated from the installed wheel")
PY
