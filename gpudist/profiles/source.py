"""Where the model of each file of a batch comes from when it is not one saved model: a lens
profile rescaled to the file's size, a lens of lensfun's database, or the lens and focal
length each photo's EXIF names. Plain data (it travels to processes and Dask workers); the
model is resolved per file, and kept per (source, size, EXIF facts) by the process."""
import hashlib
import threading
from dataclasses import dataclass
from pathlib import Path

#: resolved models kept per process: {(source, size, exif facts): model}
_RESOLVED = {}
_LOCK = threading.Lock()


@dataclass(frozen=True)
class LensSource:
    """The model of a file of size (w, h), from exactly one of: ``profile`` (any lens file of
    :func:`gpudist.profiles.read_profile`, rescaled), ``lens`` (lensfun's database, at
    ``focal`` mm, ``camera`` the body) or ``exif=True`` (the lens, focal length and camera
    each photo's EXIF names; ``lens``/``focal``/``camera`` then override what EXIF says).

    >>> LensSource(lens="Canon EF-S 18-55mm f/3.5-5.6 IS II", focal=24.0).describe()
    'lensfun: Canon EF-S 18-55mm f/3.5-5.6 IS II at 24 mm'
    """

    profile: str = None
    lens: str = None
    focal: float = None
    camera: str = None
    exif: bool = False

    def __post_init__(self):
        if (self.profile is not None) + (self.lens is not None or self.exif) != 1:
            raise ValueError("expected exactly one of model, profile, lens (or exif); got "
                             f"{self!r}")
        if self.profile is not None:
            object.__setattr__(self, "profile", str(Path(self.profile).resolve()))
            if not Path(self.profile).is_file():
                raise FileNotFoundError(f"{self.profile}: no such lens profile")
        elif not self.exif and self.focal is None:
            raise ValueError("focal: expected the focal length (mm) the lens was used at, got "
                             "None (or take it from each photo's EXIF: exif=True)")

    def describe(self, path=None):
        """The source in words (one line); with ``path``, the lens used for that file."""
        if self.profile is not None:
            return f"profile {self.profile}"
        if self.exif and path is None:
            return "lensfun: the lens and focal length of each photo's EXIF"
        lens, focal, camera = self.facts(path) if path is not None else (
            self.lens, self.focal, self.camera)
        return f"lensfun: {lens} at {focal:g} mm" + (f" on {camera}" if camera else "")

    def to_dict(self):
        """What shapes the outputs (the manifest's settings digest): the fields, and the
        profile's content (an edited profile makes every output stale)."""
        d = {k: getattr(self, k) for k in ("profile", "lens", "focal", "camera", "exif")}
        if self.profile is not None:
            d["profile_sha256"] = hashlib.sha256(Path(self.profile).read_bytes()).hexdigest()
        return d

    def facts(self, path):
        """(lens, focal, camera) for the file at ``path``: the given ones, the missing ones
        from its EXIF (ValueError naming the file when the EXIF lacks them)."""
        lens, focal, camera = self.lens, self.focal, self.camera
        if self.exif and (lens is None or focal is None):
            from .exif import read_exif
            tags = read_exif(path)
            lens = lens if lens is not None else tags.get("lens")
            focal = focal if focal is not None else tags.get("focal")
            if camera is None:
                camera = " ".join(tags[k] for k in ("make", "model") if k in tags) or None
            missing = [n for n, v in (("LensModel", lens), ("FocalLength", focal)) if v is None]
            if missing:
                raise ValueError(f"{path}: EXIF lacks {' and '.join(missing)}; expected them "
                                 "(or give --lens and --focal)")
        return lens, focal, camera

    def model_for(self, path, size):
        """The model for the file at ``path`` of (w, h) ``size`` (kept per process)."""
        size = (int(size[0]), int(size[1]))
        key = (self, size, None if self.profile is not None else self.facts(path))
        with _LOCK:
            model = _RESOLVED.get(key)
        if model is None:
            model = self._resolve(size, key[2])
            with _LOCK:
                _RESOLVED[key] = model
        return model

    def _resolve(self, size, facts):
        from .read import model_for
        if self.profile is not None:
            return model_for(size, profile=self.profile, focal=self.focal, camera=self.camera)
        lens, focal, camera = facts
        return model_for(size, lens=lens, focal=focal, camera=camera)
