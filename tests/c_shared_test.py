"""c_shared_test.py - the C API's shared library as another language's FFI sees it.

Loads libqbvh16.so with ctypes (the standard library, no numpy), opens a compiled file, reads
its info and traces rays, and checks against the qbvh16 program: the same triangle count, and
the same hits byte for byte. Also checks that the library exports the C functions of qbvh16.h
and nothing else, and that a damaged file is refused with a message.

    python3 c_shared_test.py LIBQBVH16_SO QBVH16_PROGRAM MESH SCRATCH_DIR
"""
import ctypes
import json
import os
import subprocess
import sys


class Ray(ctypes.Structure):
    _fields_ = [("org", ctypes.c_float * 3), ("tmin", ctypes.c_float),
                ("dir", ctypes.c_float * 3), ("tmax", ctypes.c_float)]


class Hit(ctypes.Structure):
    _fields_ = [("t", ctypes.c_float), ("u", ctypes.c_float), ("v", ctypes.c_float), ("prim", ctypes.c_uint32)]


class Info(ctypes.Structure):
    _fields_ = [("version_major", ctypes.c_uint16), ("version_minor", ctypes.c_uint16), ("mode", ctypes.c_int),
                ("triangles", ctypes.c_uint64), ("primitives", ctypes.c_uint64), ("file_bytes", ctypes.c_uint64),
                ("scene_min", ctypes.c_double * 3), ("scene_max", ctypes.c_double * 3)]


def npy_payload(path):
    data = open(path, "rb").read()
    assert data[:6] == b"\x93NUMPY", path
    header = 10 + data[8] + 256 * data[9]
    return data[header:]


def load(lib_path):
    lib = ctypes.CDLL(lib_path)
    scene_p = ctypes.c_void_p
    lib.qbvh16_open.argtypes = [ctypes.c_char_p, ctypes.POINTER(scene_p)]
    lib.qbvh16_open.restype = ctypes.c_int
    lib.qbvh16_open_memory.argtypes = [ctypes.c_void_p, ctypes.c_uint64, ctypes.c_char_p, ctypes.POINTER(scene_p)]
    lib.qbvh16_open_memory.restype = ctypes.c_int
    lib.qbvh16_get_info.argtypes = [scene_p, ctypes.POINTER(Info)]
    lib.qbvh16_get_info.restype = ctypes.c_int
    lib.qbvh16_trace.argtypes = [scene_p, ctypes.POINTER(Ray), ctypes.POINTER(Hit), ctypes.c_uint64, ctypes.c_int,
                                 ctypes.c_uint]
    lib.qbvh16_trace.restype = ctypes.c_int
    lib.qbvh16_close.argtypes = [scene_p]
    lib.qbvh16_last_error.restype = ctypes.c_char_p
    return lib


def exported_symbols(lib_path):
    out = subprocess.run(["nm", "-D", "--defined-only", lib_path], check=True, capture_output=True, text=True).stdout
    return sorted(line.split()[-1].split("@")[0] for line in out.splitlines() if line.split()[1] in "TtDdBbRrWwVv")


def main():
    lib_path, program, mesh, scratch = sys.argv[1:5]
    os.makedirs(scratch, exist_ok=True)
    failures = []

    symbols = exported_symbols(lib_path)
    expected = sorted(["qbvh16_open", "qbvh16_open_memory", "qbvh16_close", "qbvh16_get_info", "qbvh16_trace", "qbvh16_material",
                       "qbvh16_last_error", "qbvh16_status_string"])
    if symbols != expected:
        failures.append("exported symbols %s, expected %s" % (symbols, expected))

    lib = load(lib_path)
    for mode in ["watertight", "paper", "float"]:
        scene_path = os.path.join(scratch, "scene-%s.qbvh16" % mode)
        rays_path = os.path.join(scratch, "rays.npy")
        hits_path = os.path.join(scratch, "hits.npy")
        subprocess.run([program, "compile", mesh, "-o", scene_path, "--mode", mode, "-q"], check=True)
        info_json = json.loads(subprocess.run([program, "info", scene_path, "--json"], check=True,
                                              capture_output=True, text=True).stdout)
        subprocess.run([program, "rays", scene_path, "-o", rays_path, "--kind", "diffuse", "--count", "50000", "-q"],
                       check=True)

        scene = ctypes.c_void_p()
        if lib.qbvh16_open(scene_path.encode(), ctypes.byref(scene)) != 0:
            failures.append("%s: open failed: %s" % (mode, lib.qbvh16_last_error().decode()))
            continue
        info = Info()
        lib.qbvh16_get_info(scene, ctypes.byref(info))
        if info.triangles != info_json["triangles"]:
            failures.append("%s: %d triangles through ctypes, %d from qbvh16 info" %
                            (mode, info.triangles, info_json["triangles"]))
        if info.file_bytes != os.path.getsize(scene_path):
            failures.append("%s: file_bytes %d, the file has %d" % (mode, info.file_bytes, os.path.getsize(scene_path)))
        ray_bytes = npy_payload(rays_path)
        count = len(ray_bytes) // ctypes.sizeof(Ray)
        rays = (Ray * count).from_buffer_copy(ray_bytes)
        for any_hit in (0, 1):
            subprocess.run([program, "trace", scene_path, "--rays", rays_path, "--out", hits_path, "-q"] +
                           (["--any-hit"] if any_hit else []), check=True)
            hits = (Hit * count)()
            if lib.qbvh16_trace(scene, rays, hits, count, any_hit, 2) != 0:
                failures.append("%s: trace failed: %s" % (mode, lib.qbvh16_last_error().decode()))
            if bytes(hits) != npy_payload(hits_path):
                failures.append("%s: the %s hits through ctypes differ from the qbvh16 program's" %
                                (mode, "any" if any_hit else "closest"))
        lib.qbvh16_close(scene)
        print("%s: %d triangles, %d rays, closest and any hits identical to the program's" % (mode, info.triangles, count))

    # A damaged file (its last byte flipped, so a CRC fails) is refused with a message.
    data = bytearray(open(os.path.join(scratch, "scene-paper.qbvh16"), "rb").read())
    data[-1] ^= 0xFF
    buf = ctypes.create_string_buffer(bytes(data), len(data))
    scene = ctypes.c_void_p()
    status = lib.qbvh16_open_memory(buf, len(data), b"damaged", ctypes.byref(scene))
    message = lib.qbvh16_last_error().decode()
    if status == 0 or "damaged" not in message:
        failures.append("a damaged file: status %d, message %r" % (status, message))

    for f in failures:
        print("c_shared_test: FAIL: " + f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
