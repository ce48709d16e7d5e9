"""A folder of photos: ``gpudist undistort DIR -o OUT/ [--jobs N]`` against what users run
today, cv2.undistort per file in a multiprocessing Pool (and its better form: the map built
once per process with initUndistortRectifyMap, then cv2.remap), same camera, same grid, linear.

Every run is a fresh command (interpreter, imports, workers and all), as a user meets it;
configurations interleaved, medians of files/s. The photos are the real chessboard JPEGs of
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


def _photos(copies):
    folder = Path(tempfile.mkdtemp(prefix="bench_batch_"))
    src = folder / "photos"
    src.mkdir()
    for photo in sorted((DATA / "chessboard_opencv").glob("*.jpg")):
        for i in range(copies):
            shutil.copyfile(photo, src / f"{photo.stem}_{i}.jpg")
    return folder, src


def _commands(src, out, model, jobs):
    py = [sys.executable]
    me = str(Path(__file__).resolve())
    cmds = {}
    for n in jobs:
        tag = f"j{n}"
        cmds[f"gpudist {tag}"] = py + ["-m", "gpudist", "undistort", str(src), "-m", model,
                                      "-o", f"{out}/", "--framing", "same", "-q", "--jobs",
                                      str(n)]
        if n > 1:
            cmds[f"gpudist {tag} processes"] = cmds[f"gpudist {tag}"] + ["--cluster",
                                                                         "processes"]
        cmds[f"cv2.undistort pool {tag}"] = py + [me, "--peer", str(src), str(out), str(n)]
        cmds[f"cv2 map once + remap pool {tag}"] = cmds[f"cv2.undistort pool {tag}"] + ["once"]
    return cmds


def _check(src, outs):
    """Ours and OpenCV's outputs of one photo agree (mean |difference| in grey levels)."""
    import cv2
    import numpy as np
    name = sorted(os.listdir(src))[0]
    a, b = (cv2.imread(str(o / name), cv2.IMREAD_UNCHANGED).astype(np.int16) for o in outs)
    diff = np.abs(a - b)
    return float(diff.mean()), float(np.percentile(diff, 99))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--copies", type=int, default=10, help="copies of each of the 26 photos")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--jobs", default="1,2")
    args = ap.parse_args()
    folder, src = _photos(args.copies)
    n_files = len(os.listdir(src))
    from gpudist.profiles import read_profile
    model = str(folder / "camera.json")
    read_profile(CAMERA).save(model)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmds = _commands(src, folder / "out", model, [int(j) for j in args.jobs.split(",")])
    times = {name: [] for name in cmds}
    for r in range(args.repeats + 1):                           # round 0: warm-up
        for name, cmd in cmds.items():
            out = folder / "out"
            shutil.rmtree(out, ignore_errors=True)
            out.mkdir()
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env=env, cwd=folder)
            if r:
                times[name].append(time.perf_counter() - t0)
            if r == 0 and name.startswith("cv2.undistort pool j1"):
                shutil.copytree(out, folder / "peer_out")
            if r == 0 and name == "gpudist j1":
                shutil.copytree(out, folder / "ours_out")
    mean_diff, p99 = _check(src, (folder / "ours_out", folder / "peer_out"))
    assert mean_diff < 2.0, mean_diff                          # correct before recorded
    print(f"\n{n_files} photos 640x480 JPEG, {os.cpu_count()} cores (machine shared); "
          f"ours vs cv2.undistort: mean |diff| {mean_diff:.2f}, p99 {p99:.0f} grey levels")
    med = {name: statistics.median(v) for name, v in times.items()}
    base = {name: f"cv2.undistort pool {name.split()[1]}" for name in med
            if name.startswith("gpudist")}
    for name, s in med.items():
        rng = f"{n_files / max(times[name]):.1f}-{n_files / min(times[name]):.1f}"
        ratio = f"  {med[base[name]] / s:5.2f}x the files/s of {base[name]}" \
            if name in base else ""
        print(f"  {name:<34s} {n_files / s:7.1f} files/s (range {rng}){ratio}")
    write_json("batch", {"env": environment(), "files": n_files, "seconds": times,
                         "files_per_s_median": {k: n_files / v for k, v in med.items()},
                         "mean_abs_diff": mean_diff, "threads_per_job": "cores // jobs"})
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--peer":
        peer_main(sys.argv[2], sys.argv[3], int(sys.argv[4]), len(sys.argv) > 5)
    else:
        main()
