"""Many files at once: ``gpudist undistort IN... -o DIR/`` and :func:`undistort_files`, in
this process, a process pool or on Dask, resumable through the folder's ``manifest.jsonl``."""
import concurrent.futures
import os

from .._atomic import sweep_stale_folder
from .._checks import as_path
from . import single
from .inputs import MANIFEST, expand_inputs, output_paths
from .manifest import DONE, FAILED, SKIPPED, Manifest, make_row, settings_key
from .progress import Progress
from .schedule import CLUSTERS, default_cluster, open_client, run_dask, run_here, run_pool

__all__ = ["undistort_files", "open_client", "expand_inputs", "default_cluster", "CLUSTERS",
           "MANIFEST", "DONE", "SKIPPED", "FAILED"]


def _earlier_row(manifest, src, dst, key, overwrite):
    """The row of a file decided before it runs: skipped (an earlier row vouches for its
    output), failed (an output exists that none vouches for, without ``overwrite``), or
    None (to run)."""
    if overwrite:
        return None
    earlier = manifest.vouches(src, dst, key)
    if earlier is not None:
        return make_row(src, dst, SKIPPED, kind=earlier.get("kind"),
                        frames=earlier.get("frames", 0), bytes=earlier["bytes"],
                        mtime_ns=earlier["mtime_ns"])
    if os.path.lexists(dst):
        return make_row(src, dst, FAILED, error=f"ValueError: {dst}: exists, and no finished "
                        f"row of {MANIFEST} (with these settings) vouches for it; expected a "
                        "new path (or pass overwrite=True to replace it)")
    return None


def undistort_files(files, out_dir, model, client=None, *, overwrite=False, progress=False,
                    on_row=None, threads=2, **options):
    """Undistort many images and videos into the folder ``out_dir`` (each as
    ``out_dir/<its name>``), one map per (model, size) per process; returns the manifest rows.

    >>> rows = undistort_files(["a.jpg", "clips/"], "out", "model.json")   # doctest: +SKIP
    >>> [r["status"] for r in rows]                                        # doctest: +SKIP
    ['done', 'done', 'skipped']

    Parameters
    ----------
    files : path or sequence of paths
        Files, folders (their images and videos by suffix, not recursively) and glob
        patterns (:func:`gpudist.batch.inputs.expand_inputs`). Two inputs of one name are
        refused (ValueError): one output would replace the other.
    out_dir : path
        The output folder (made when missing); it also gets ``manifest.jsonl``.
    model : model, path or LensSource
        As :func:`gpudist.video.undistort_file` (a JSON path is read once, here); a
        :class:`gpudist.profiles.source.LensSource` (a lens profile, a lens of lensfun's
        database, or each photo's EXIF) gives each file the model for its size, and its row
        says which lens (``lens``).
    client : None, distributed.Client or concurrent.futures.Executor
        None: every file in this process, in order. A Dask client: one task per file on its
        workers (paths must be valid there); a worker lost mid-file leaves no output and the
        scheduler runs the file again. An executor (a process pool): one task per file, no
        retry. See :func:`open_client`.
    threads : int
        With no client: files at once in this process (one is read and encoded while the
        device resamples another).
    overwrite : bool
        Replace existing outputs (and run every file again). Without it an output that an
        earlier row of the manifest vouches for (same input, settings, size and time) is
        skipped, and any other existing output fails its row.
    progress : bool
        A tqdm bar over the files, with the frames written.
    on_row : callable or None
        Called with each row as its file ends; a string it returns is printed (above the
        bar).
    **options
        Passed to :func:`gpudist.video.undistort_file` per file (interpolation, fill, output,
        rescale_model, codec, preset, crf, ...).

    Returns
    -------
    list of dict, one per input in order: ``input``, ``output``, ``status`` ("done",
    "skipped" or "failed"), ``kind`` ("image", "video" or None), ``frames``, ``seconds``,
    ``error`` (None or "Type: message"), and ``worker`` (host:pid), ``bytes``, ``mtime_ns``
    (of the output), ``settings`` (a digest of model and options), ``warnings``.
    """
    inputs = expand_inputs(files)
    protected = [model] if isinstance(model, (str, os.PathLike)) else []
    model = single.as_model(model)
    out_dir = as_path(out_dir, "out_dir")
    dsts = output_paths(inputs, out_dir, protected)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(out_dir / MANIFEST)
    key = settings_key(model, options)
    bar = Progress(len(inputs), progress)
    rows = {}

    def finish(i, row):
        row.update(input=str(inputs[i]), output=str(dsts[i]), settings=key)
        rows[i] = row
        manifest.append(row)
        bar.finished(row["input"], row["frames"] if row["status"] == DONE else 0)
        text = None if on_row is None else on_row(row)
        if text is not None:
            bar.write(text)

    try:
        tasks = []
        for i, (src, dst) in enumerate(zip(inputs, dsts)):
            row = _earlier_row(manifest, src, dst, key, overwrite)
            if row is None:
                tasks.append((i, src, dst))
            else:
                finish(i, row)
        # stale temporary files of killed runs: one sweep of the folder before the files
        # (not one per file) and one after them (those of workers lost during the batch)
        sweep_stale_folder(out_dir)
        options = dict(options, overwrite=overwrite, sweep=False)
        if client is None:
            run_here(tasks, model, options, finish, bar, threads)
        elif isinstance(client, concurrent.futures.Executor):
            run_pool(client, tasks, model, options, finish)
        else:
            run_dask(client, tasks, model, options, finish, bar)
    finally:
        bar.close()
        manifest.compact(inputs)
        sweep_stale_folder(out_dir)
    return [rows[i] for i in sorted(rows)]
