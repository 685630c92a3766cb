#!/bin/sh
# pathtrace_test.sh CHECK QBVH16 QBVH16_PATHTRACE MESH TMPDIR - the benchmark's CTest checks.
#   smoke:   2 passes at 128x96 exit 0, write an EXR, and report a finite, positive image mean;
#   threads: the image of 1 thread equals the image of 2 threads, byte for byte (EXR and hash);
#   framed:  a file stored in a local frame (--frame always) renders as well.
set -eu
check=$1 qbvh16=$2 pathtrace=$3 mesh=$4 tmp=$5
[ -f "$mesh" ] || { echo "missing test mesh $mesh (configure with QBVH16_BUILD_TESTS=ON unpacks it)"; exit 1; }
rm -rf "$tmp" && mkdir -p "$tmp"
frame=never
[ "$check" = framed ] && frame=always
"$qbvh16" compile "$mesh" -o "$tmp/bunny.qbvh16" --frame "$frame" -q

render() {  # render THREADS NAME
  "$pathtrace" "$tmp/bunny.qbvh16" --width 128 --height 96 --passes 2 --threads "$1" --out "$tmp/$2.exr" --json > "$tmp/$2.json"
  [ -s "$tmp/$2.exr" ] || { echo "no image written: $tmp/$2.exr"; exit 1; }
  cat "$tmp/$2.json"
}

# The mean must be a finite number above 0: a black or NaN image means the lights, the
# normals or the accumulation broke.
check_mean() {
  python3 -c 'import json, math, sys
j = json.load(open(sys.argv[1]))
m = j["image_mean"]
ok = isinstance(m, float) and math.isfinite(m) and m > 0 and j["rays_total"] > 0
sys.exit(0 if ok else "bad image mean %r" % m)' "$1"
}

case "$check" in
  smoke | framed)
    render 1 one
    check_mean "$tmp/one.json"
    ;;
  threads)
    render 1 one
    render 2 two
    cmp "$tmp/one.exr" "$tmp/two.exr"
    python3 -c 'import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
sys.exit(0 if a["image_hash"] == b["image_hash"] and a["rays_total"] == b["rays_total"] else "1 and 2 threads differ")' \
      "$tmp/one.json" "$tmp/two.json"
    ;;
  *) echo "unknown check $check"; exit 2 ;;
esac
