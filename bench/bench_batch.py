"""A folder of photos: ``gpudist undistort DIR -o OUT/ [--jobs N]`` against what users run
today, cv2.undistort per file in a multiprocessing Pool (and its better form: the map built
once per process with initUndistortRectifyMap, then cv2.remap), same camera, same grid, linear.

Every run is a fresh command (interpreter, imports, workers and all), as a user meets it;
configurations interleaved, medians of files/s; each also over one photo, its start-up. The photos are the real chessboard JPEGs of
../shared/data (640x480, OpenCV's samples) with the camera calibrated from them
(lens_profiles/opencv/left_camera.yml), copied --copies times under distinct names.

Usage: python bench/bench_batch.py [--copies 10] [--repeats 3] [--jobs 1,2]
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import environment, write_json

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CAMERA = DATA / "lens_profiles" / "opencv" / "left_camera.yml"


def _peer_init(camera, threads, map_once):
    """A Pool worker of the peer: OpenCV's threads, the camera, the map if built once."""
    import cv2
    cv2.setNumThreads(threads)
    fs = cv2.FileStorage(camera, cv2.FILE_STORAGE_READ)
    K, dist = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    size = (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real()))
    maps = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_16SC2) if map_once \
        else None
    globals()["_PEER"] = (K, dist, maps)


def _peer_file(paths):
    """One file of the peer: read, cv2.undistort (or remap with the kept map), write."""
    import cv2
    src, dst = paths
    K, dist, maps = _PEER
    img = cv2.imread(src, cv2.IMREAD_UNCHANGED)
    if maps is None:
        out = cv2.undistort(img, K, dist)                     # newCameraMatrix = K, linear
    else:
        out = cv2.remap(img, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    cv2.imwrite(dst, out)


def peer_main(src_dir, out_dir, jobs, map_once):
    """The peer as a user's script: a Pool of ``jobs`` processes over the folder."""
    import multiprocessing
    files = sorted(os.listdir(src_dir))
    tasks = [(os.path.join(src_dir, f), os.path.join(out_dir, f)) for f in files]
    threads = max(1, (os.cpu_count() or 1) // jobs)
    if jobs == 1:
        _peer_init(str(CAMERA), threads, map_once)
        for t in tasks:
            _peer_file(t)
        return
    with multiprocessing.Pool(jobs, _peer_init, (str(CAMERA), threads, map_once)) as pool:
        pool.map(_peer_file, tasks, chunksize=4)


def _photos(folder, copies):
    """folder/photos (the 26 photos, ``copies`` times) and folder/one (one of them)."""
    src, one = folder / "photos", folder / "one"
    src.mkdir()
    one.mkdir()
    for photo in sorted((DATA / "chessboard_opencv").glob("*.jpg")):
        for i in range(copies):
            shutil.copyfile(photo, src / f"{photo.stem}_{i}.jpg")
    shutil.copyfile(photo, one / photo.name)
    return src, one


def _commands(model, jobs):
    """name -> function(src, out) -> argv: ours (its defaults: 2 threads a process; also 1)
    and the two peers, per job count."""
    py, me = sys.executable, str(Path(__file__).resolve())
    cmds = {}
    for n in jobs:
        ours = ["-m", "gpudist", "undistort", "SRC", "-m", model, "-o", "OUT/", "--framing",
                "same", "-q", "--jobs", str(n)]
        if n == 1:
            cmds["gpudist j1 t1"] = ours + ["--threads", "1"]
            cmds["gpudist j1 t2"] = ours
        else:
            cmds[f"gpudist j{n} t2 LocalCluster"] = ours
            cmds[f"gpudist j{n} processes"] = ours + ["--cluster", "processes"]
        cmds[f"cv2.undistort j{n}"] = [me, "--peer", "SRC", "OUT", str(n)]
        cmds[f"cv2 map once + remap j{n}"] = [me, "--peer", "SRC", "OUT", str(n), "once"]
    return {name: (lambda src, out, a=argv: [py] + [str(src) if x == "SRC" else
                                                   str(out) if x == "OUT" else
                                                   f"{out}/" if x == "OUT/" else x
                                                   for x in a])
            for name, argv in cmds.items()}


def _check(name, outs):
    """Ours and OpenCV's outputs of one photo agree (mean and 99th percentile |difference|,
    grey levels)."""
    import cv2
    import numpy as np
    a, b = (cv2.imread(str(o / name), cv2.IMREAD_UNCHANGED).astype(np.int16) for o in outs)
    diff = np.abs(a - b)
    return float(diff.mean()), float(np.percentile(diff, 99))


def _run(cmd, out, env, cwd):
    """Seconds of the command ``cmd`` writing into a fresh ``out``."""
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=cwd)
    return time.perf_counter() - t0


def _time_all(cmds, folder, src, one, repeats, env):
    """{name: ([seconds over the folder], [seconds over one photo])}, interleaved rounds
    (round 0 a warm-up whose outputs are kept for the check)."""
    times = {name: ([], []) for name in cmds}
    for r in range(repeats + 1):
        for name, cmd in cmds.items():
            out = folder / "out"
            t_all = _run(cmd(src, out), out, env, folder)
            if r == 0 and name in ("gpudist j1 t2", "cv2.undistort j1"):
                shutil.copytree(out, folder / name.replace(" ", "_"))
            t_one = _run(cmd(one, out), out, env, folder)
            if r:
                times[name][0].append(t_all)
                times[name][1].append(t_one)
    return times


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--copies", type=int, default=10, help="copies of each of the 26 photos")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--jobs", default="1,2")
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_batch_"))
    src, one = _photos(folder, args.copies)
    n = len(os.listdir(src))
    from gpudist.profiles import read_profile
    model = str(folder / "camera.json")
    read_profile(CAMERA).save(model)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmds = _commands(model, [int(j) for j in args.jobs.split(",")])
    times = _time_all(cmds, folder, src, one, args.repeats, env)
    mean_diff, p99 = _check(sorted(os.listdir(src))[0], (folder / "gpudist_j1_t2",
                                                         folder / "cv2.undistort_j1"))
    assert mean_diff < 2.0, mean_diff                          # correct before recorded
    print(f"\n{n} photos 640x480 JPEG, {os.cpu_count()} cores (machine shared); PoCL threads "
          f"a process: cores // jobs, OpenCV's the same; ours vs cv2.undistort: mean |diff| "
          f"{mean_diff:.2f}, p99 {p99:.0f} grey levels")
    rates = {}
    for name, (t_all, t_one) in times.items():
        med, start = statistics.median(t_all), statistics.median(t_one)
        after = (n - 1) / (med - start) if med > start else float("nan")
        rates[name] = {"files_per_s": n / med, "range": [n / max(t_all), n / min(t_all)],
                       "start_s": start, "after_start_files_per_s": after}
    for name, r in rates.items():
        jobs = next(t for t in name.split() if t[0] == "j" and t[1:].isdigit())
        peer = rates[f"cv2.undistort {jobs}"]
        print(f"  {name:<28s} {r['files_per_s']:6.1f} files/s ({r['range'][0]:.1f}-"
              f"{r['range'][1]:.1f}; {r['files_per_s'] / peer['files_per_s']:4.2f}x "
              f"cv2.undistort {jobs}); start {r['start_s']:.2f} s, then "
              f"{r['after_start_files_per_s']:.1f} files/s "
              f"({r['after_start_files_per_s'] / peer['after_start_files_per_s']:4.2f}x)")
    write_json("batch", {"env": environment(), "files": n, "seconds": times, "rates": rates,
                         "mean_abs_diff": mean_diff, "p99_abs_diff": p99})
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--peer":
        peer_main(sys.argv[2], sys.argv[3], int(sys.argv[4]), len(sys.argv) > 5)
    else:
        main()
