"""PlaneEngine: undistort planar YUV (and planar RGB) video frames plane by plane on the device.

It takes a :class:`~gpudist.maps.DistortionMap` (or an :class:`~gpudist.Undistorter`, for its
map, interpolation and fill), asks it for the map of every plane geometry
(:meth:`DistortionMap.plane`), packs one map per geometry (kernels/planes.cl), and resamples
frames held in reused, padded device planes (double buffers).
"""
import numpy as np
import pyopencl as cl

from .._checks import choice
from .._optional import require
from ..cl.engine import Engine, round_up
from ..resample import INTERPOLATIONS, check_fill
from .formats import SITINGS, fill_values, layout, siting_offset

#: border of the padded device planes, pixels (the cubic kernel reads up to 3 beyond a
#: clamped source point)
PAD = 4
#: work-group of the plane kernels; output grids are padded to whole groups
LOCAL = (64, 4)
FRAC_BITS = 10
#: output pixels per work-item of remap_plane_block (kernels/planes.cl BLOCK), and its
#: work-group: 4 blocks of 4 rows, the same (64, 4) pixels as LOCAL, so one grid serves both
BLOCK = 16
LOCAL_BLOCK = (LOCAL[0] // BLOCK, LOCAL[1])


class _Geometry:
    """The planes of one size (and one map): luma, or the chroma planes."""

    def __init__(self, shift_x, shift_y, src_size, out_size, channels, nplanes):
        self.shift = (shift_x, shift_y)
        self.src_size, self.out_size = src_size, out_size
        self.channels, self.nplanes = channels, nplanes
        w, h = src_size
        self.stride_px = w + 2 * PAD                     # padded source row, pixels
        self.src_rows = h + 2 * PAD
        self.grid = (round_up(out_size[0], LOCAL[0]), round_up(out_size[1], LOCAL[1]))
        self.map_float = None                            # float2 map of this plane size
        self.map_packed = None                           # packed or padded map for the kernel
        self.kernel = None
        self.launch = (self.grid, LOCAL)                 # the kernel's global and local size


class PlaneEngine(Engine):
    """Plane-wise resampling of video frames of one pixel format through a distortion map.

    >>> import av
    >>> from gpudist import RadialModel, Undistorter
    >>> u = Undistorter(RadialModel((159.5, 119.5), [1, 0, 2e-6]), size=(320, 240))
    >>> eng = PlaneEngine(u, "yuv420p")
    >>> out = eng(av.VideoFrame(320, 240, "yuv420p"))
    >>> out.format.name, out.width, out.height          # the frame's format and size
    ('yuv420p', 320, 240)

    Parameters
    ----------
    source : DistortionMap or Undistorter
        The map (the luma plane's; sizes, context); an Undistorter gives its map, and its
        interpolation and fill in place of the arguments below.
    pix_fmt : str
        One of :data:`gpudist.video.formats.LAYOUTS` (yuv420p, nv12, yuv444p, 10-bit, gray,
        planar RGB, ...).
    chroma_siting : {"left", "center", "topleft"} or None
        Where chroma samples sit (docs/conventions.md); None: the format's default (left,
        center for the JPEG yuvj formats).
    colorspace, color_range : int or None
        FFmpeg's AVColorSpace / AVColorRange of the frames, for the fill colour (2 = full).
    slots : int
        Frames in flight (device buffer sets), 2 for double buffering.
    profile : bool
        Own queue with profiling: :meth:`stage_seconds` then reports device time per stage.
    zero_copy : bool or None
        Write results into the output frames in place (None: on host-unified devices).
    transfer_queue : bool or None
        Uploads and downloads on a queue of their own, ordered against the kernels by events
        (each slot's upload waits for the kernel that last read it, each kernel for its
        uploads and for the download that last read its slot's output), so that a discrete
        GPU copies one frame while it resamples another. None: where the frames are copied
        (not zero-copy); on host-unified memory there is nothing to overlap (the copies run
        on the same cores as the kernels) and one in-order queue does it all.
    interpolation : {"nearest", "linear", "cubic"}
        With a DistortionMap: the resampling.
    fill : float or sequence of floats
        With a DistortionMap: an RGB colour on the 8-bit scale, or one grey level.

    One thread submits (the pipeline's feeding thread): the slots rotate and the engine's
    own kernels take their frame buffers per call, so concurrent :meth:`submit` calls would
    mix frames.
    """

    def __init__(self, source, pix_fmt, chroma_siting=None, colorspace=None,
                 color_range=None, slots=2, profile=False, zero_copy=None,
                 interpolation="linear", fill=0, transfer_queue=None):
        dmap = getattr(source, "distortion_map", source)
        if source is not dmap:                           # an Undistorter: its settings
            interpolation, fill = source.interpolation, source.fill
        self.distortion_map = dmap
        self.layout = layout(pix_fmt)
        self.pix_fmt = pix_fmt
        self.siting = self.layout.siting if chroma_siting is None else choice(
            chroma_siting, "chroma_siting", SITINGS)
        if not (isinstance(slots, int) and slots >= 1):
            raise ValueError(f"slots: expected a positive integer, got {slots!r}")
        self.interpolation = choice(interpolation, "interpolation", INTERPOLATIONS)
        super().__init__(like=dmap, profile=profile)
        self.size, self.out_size = dmap.size, dmap.out_size
        self._stage_ns = {"upload": 0, "kernel": 0, "download": 0}
        full = None if color_range is None else color_range == 2
        self.fills = fill_values(self.layout, self._rgb_fill(check_fill(fill)), colorspace,
                                 full, height=self.size[1])
        self._dtype = np.dtype(np.uint8 if self.layout.itemsize == 1 else np.uint16)
        wide = bool(self.device.type & cl.device_type.CPU)
        #: kernels write into the output frames in place (host-unified memory: CPU devices)
        self.zero_copy = bool(self.device.host_unified_memory) if zero_copy is None else \
            bool(zero_copy)
        self._geoms = self._plan()
        for g in self._geoms:
            g.map_float = dmap.plane(g.shift, siting_offset(self.siting, *g.shift)).buffer
        dmap.finish()                                    # the maps are complete (any queue)
        for g in self._geoms:
            self._pack_map(g)
            g.kernel = self._kernel_for(g, wide)
        self._pending_profile = []
        self._slots = [self._new_slot() for _ in range(slots)]
        #: per slot, the events a reuse waits for: (its kernels, its downloads)
        self._slot_events = [([], []) for _ in range(slots)]
        self._next = 0
        separate = not self.zero_copy if transfer_queue is None else bool(transfer_queue)
        self.transfer_queue = cl.CommandQueue(self.context, properties=self.queue.properties) \
            if separate else self.queue
        self.queue.finish()

    # -- set-up -----------------------------------------------------------------------------
    @staticmethod
    def _rgb_fill(fill):
        vals = tuple(fill)
        if len(vals) == 1:
            vals = vals * 3
        vals = vals[:3]
        if any(v < 0 or v > 255 for v in vals):
            raise ValueError(f"fill: expected an RGB colour (or one grey level) in 0..255 for "
                             f"video frames, got {fill}")
        return vals

    def _plan(self):
        """Group the planes by geometry: one map and one kernel launch per group (U and V
        share theirs)."""
        w, h = self.size
        wo, ho = self.out_size
        groups = {}
        for k, p in enumerate(self.layout.planes):
            groups.setdefault((p.shift_x, p.shift_y, p.channels), []).append(k)
        geoms = []
        for (sx, sy, ch), idx in groups.items():
            planes = [self.layout.planes[k] for k in idx]
            # one launch serves at most two planes; the rest (G, B, R, A at full size) repeat
            for start in range(0, len(planes), 2):
                part = planes[start:start + 2]
                g = _Geometry(sx, sy, part[0].size(w, h), part[0].size(wo, ho), ch, len(part))
                g.planes = part
                geoms.append(g)
        return geoms

    def _pack_map(self, g):
        """The plane map in the form g's kernel reads (kernels/planes.cl)."""
        cw, ch = g.out_size
        gw, gh = g.grid
        sw, sh = g.src_size
        if self.interpolation == "cubic":
            g.map_packed = cl.Buffer(self.context, cl.mem_flags.READ_WRITE, size=gw * gh * 8)
            k = self._k("pad_plane_map")
            k(self.queue, g.grid, LOCAL, g.map_float, np.int32(cw), np.int32(ch),
              g.map_packed, np.int32(gw), np.int32(gh), np.int32(sw), np.int32(sh))
        else:
            g.map_packed = cl.Buffer(self.context, cl.mem_flags.READ_WRITE, size=gw * gh * 8)
            k = self._k("pack_plane_map", CHANNELS=g.channels,
                        NEAREST=int(self.interpolation == "nearest"))
            k(self.queue, g.grid, LOCAL, g.map_float, np.int32(cw), np.int32(ch),
              g.map_packed, np.int32(gw), np.int32(gh), np.int32(sw), np.int32(sh),
              np.int32(g.stride_px))

    def _k(self, name, **defines):
        base = dict(PAD=PAD, FRAC_BITS=FRAC_BITS)
        base.update(defines)
        return self.kernel("planes.cl", name, **base)

    def _kernel_for(self, g, wide):
        """g's resampling kernel; sets g.launch. On CPU devices single-channel planes take
        remap_plane_block (sixteen pixels per work-item, no vector gathers), elsewhere one
        pixel per work-item."""
        bits = 8 * self._dtype.itemsize
        name = "remap_plane_cubic" if self.interpolation == "cubic" else "remap_plane"
        if wide and name == "remap_plane" and g.channels == 1:
            name = "remap_plane_block"
            g.launch = ((g.grid[0] // BLOCK, g.grid[1]), LOCAL_BLOCK)
        guard = int(self.zero_copy and tuple(g.grid) != tuple(g.out_size))
        shared = self._k(name, PIXEL_T="uchar" if bits == 8 else "ushort", PIXEL_BITS=bits,
                         CHANNELS=g.channels, NPLANES=g.nplanes, WIDE_TAPS=int(wide),
                         GUARD=guard)
        # the engine's own kernel object: the arguments that never change are set once here
        # (PoCL takes ~13 us per scalar argument set), the buffers per frame (submit)
        kernel = cl.Kernel(shared.program, shared.function_name)
        for i, value in ((2, np.int32(g.stride_px * g.channels)), (3, g.map_packed),
                         (7, np.int32(g.grid[0])), (8, np.int32(g.out_size[0])),
                         (9, np.int32(g.out_size[1]))):
            kernel.set_arg(i, value)
        g.dst_stride = None                              # set at the first frame
        return kernel

    def _new_slot(self):
        """One set of padded source planes (border preset to the fill) and output planes."""
        isz = self._dtype.itemsize
        slot = []
        for g in self._geoms:
            srcs, dsts = [], []
            for p in g.planes:
                nbytes = g.stride_px * g.src_rows * g.channels * isz + 16   # +16: wide loads
                buf = cl.Buffer(self.context, cl.mem_flags.READ_WRITE, size=nbytes)
                pattern = np.array(self.fills[self.layout.planes.index(p)], dtype=self._dtype)
                cl.enqueue_fill_buffer(self.queue, buf, pattern, 0,
                                       nbytes // pattern.nbytes * pattern.nbytes)
                srcs.append(buf)
                if not self.zero_copy:           # else the kernels write into the frames
                    dsts.append(cl.Buffer(self.context, cl.mem_flags.READ_WRITE,
                                          size=g.grid[0] * g.grid[1] * g.channels * isz))
            slot.append((srcs, dsts))
        return slot

    # -- frames -----------------------------------------------------------------------------
    def check_frame(self, frame):
        """Raise TypeError/ValueError unless ``frame`` is an av.VideoFrame of the engine's
        format and size."""
        fmt = getattr(getattr(frame, "format", None), "name", None)
        if fmt is None or not hasattr(frame, "planes"):
            raise TypeError(f"frame: expected an av.VideoFrame, got {type(frame).__name__}")
        if fmt != self.pix_fmt:
            raise ValueError(f"frame: expected pixel format {self.pix_fmt}, got {fmt}")
        if (frame.width, frame.height) != tuple(self.size):
            raise ValueError(f"frame: expected size {self.size[0]}x{self.size[1]}, got "
                             f"{frame.width}x{frame.height}")

    def _copy_args(self, g, host_pitch, rows, device_side):
        isz = self._dtype.itemsize
        w_bytes = g.src_size[0] * g.channels * isz if device_side == "src" else \
            g.out_size[0] * g.channels * isz
        if device_side == "src":
            origin = (PAD * g.channels * isz, PAD)
            pitch = g.stride_px * g.channels * isz
        else:
            origin = (0, 0)
            pitch = g.grid[0] * g.channels * isz
        return dict(buffer_origin=origin, host_origin=(0, 0), region=(w_bytes, rows),
                    buffer_pitches=(pitch,), host_pitches=(host_pitch,))

    def submit(self, frame, out_frame=None):
        """Enqueue upload, resampling and output of ``frame`` (av.VideoFrame) into
        ``out_frame`` (a new frame when None) without waiting; returns a :class:`Pending`
        whose ``wait()`` gives the finished frame. ``frame`` must stay alive until then (the
        Pending holds it); the slot is reused ``slots`` submissions later (the in-order queue
        orders the reuse, or with a transfer queue the events of the slot's last use). On
        host-unified devices (PoCL on the CPU) the kernels write into
        the output frame's planes in place; elsewhere the planes are downloaded."""
        self.check_frame(frame)
        wo, ho = self.out_size
        if out_frame is None:
            av = require("av", "video frames")
            out_frame = av.VideoFrame(wo, ho, self.pix_fmt)
        i = self._next
        slot, (last_runs, last_downs) = self._slots[i], self._slot_events[i]
        self._next = (i + 1) % len(self._slots)
        q, tq = self.queue, self.transfer_queue
        # one in-order queue orders everything itself; two queues need the events
        two = tq is not q
        mf = cl.mem_flags
        isz = self._dtype.itemsize
        ups, runs, downs, mapped = [], [], [], []
        for g, (srcs, dsts) in zip(self._geoms, slot):
            g_ups = []
            for p, buf in zip(g.planes, srcs):
                plane = frame.planes[p.index]
                host = np.frombuffer(plane, dtype=np.uint8)
                g_ups.append(cl.enqueue_copy(tq, buf, host, is_blocking=False,
                                             wait_for=last_runs if two else None,
                                             **self._copy_args(g, plane.line_size,
                                                               g.src_size[1], "src")))
            ups.extend(g_ups)
            s1 = srcs[1] if g.nplanes == 2 else srcs[0]
            outs = [out_frame.planes[p.index] for p in g.planes]
            if self.zero_copy:
                hosts = [np.frombuffer(pl, dtype=np.uint8) for pl in outs]
                targets = [cl.Buffer(self.context, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=h)
                           for h in hosts]
                dst_stride = outs[0].line_size // (isz * g.channels)
            else:
                targets = dsts
                dst_stride = g.grid[0]
            d1 = targets[1] if g.nplanes == 2 else targets[0]
            run = self._launch(g, (srcs[0], s1, targets[0], d1), dst_stride,
                               g_ups + last_downs if two else None)
            runs.append(run)
            for pl, buf in zip(outs, targets):
                if self.zero_copy:
                    # map for reading: the host sees what the kernel wrote (a no-op copy
                    # on host-unified memory); unmapped in Pending.wait
                    arr, ev = cl.enqueue_map_buffer(q, buf, cl.map_flags.READ, 0,
                                                    (pl.buffer_size,), np.uint8,
                                                    is_blocking=False)
                    mapped.append(arr)
                    downs.append(ev)
                else:
                    host = np.frombuffer(pl, dtype=np.uint8)
                    downs.append(cl.enqueue_copy(tq, host, buf, is_blocking=False,
                                                 wait_for=[run] if two else None,
                                                 **self._copy_args(g, pl.line_size,
                                                                   g.out_size[1], "dst")))
        if two:
            self._slot_events[i] = (runs, downs)
            q.flush()           # a wait on one queue's event must not wait on the other's
            tq.flush()
        if self.profile:
            self._pending_profile.append((ups, runs, downs))
        return Pending(self, frame, out_frame, downs, mapped)

    def _launch(self, g, buffers, dst_stride, wait_for):
        """Enqueue g's kernel on (src0, src1, dst0, dst1) ``buffers`` with output rows of
        ``dst_stride`` elements; the other arguments were set with the kernel."""
        k = g.kernel
        for i, buf in zip((0, 1, 4, 5), buffers):
            k.set_arg(i, buf)
        if dst_stride != g.dst_stride:
            k.set_arg(6, np.int32(dst_stride))
            g.dst_stride = dst_stride
        return cl.enqueue_nd_range_kernel(self.queue, k, *g.launch, wait_for=wait_for)

    def __call__(self, frame):
        """Undistort one av.VideoFrame; returns a new av.VideoFrame (same format, the
        Undistorter's output size) carrying the input's pts, time base and colour tags."""
        return self.submit(frame).wait()

    def _add_profile(self, entry):
        for name, evs in zip(("upload", "kernel", "download"), entry):
            for e in evs:
                e.wait()
                self._stage_ns[name] += e.profile.end - e.profile.start

    def fold_profile(self):
        """Add the device time of the frames whose commands have completed to the totals and
        drop their events (a long run keeps totals, not one record per frame); never
        blocks."""
        done = cl.command_execution_status.COMPLETE
        while self._pending_profile and all(
                e.command_execution_status == done for evs in self._pending_profile[0]
                for e in evs):
            self._add_profile(self._pending_profile.pop(0))

    def stage_seconds(self):
        """Device seconds spent so far in upload, kernel and download (profile=True)."""
        for entry in self._pending_profile:
            self._add_profile(entry)
        self._pending_profile = []
        return {k: v * 1e-9 for k, v in self._stage_ns.items()}

    # -- for tests and the reference ---------------------------------------------------------
    def plane_maps(self):
        """[(Plane, (h, w, 2) float32 map of that plane)] as built on the device."""
        out = []
        for g in self._geoms:
            host = self.distortion_map.plane(g.shift, siting_offset(self.siting, *g.shift)).host()
            out.extend((p, host) for p in g.planes)
        return out


class Pending:
    """A frame in flight on the device (:meth:`PlaneEngine.submit`)."""

    def __init__(self, engine, frame, out_frame, events, mapped):
        self.engine, self.frame, self.out_frame = engine, frame, out_frame
        self.events, self._mapped = events, mapped

    def done(self):
        """True once every download (or map) of the frame has completed; never blocks."""
        return all(e.command_execution_status == cl.command_execution_status.COMPLETE
                   for e in self.events)

    def wait(self):
        """Wait for the frame; returns the output av.VideoFrame with the input's pts, time
        base and colour tags."""
        cl.wait_for_events(self.events)
        for arr in self._mapped:
            arr.base.release(self.engine.queue)
        self._mapped = []
        copy_frame_props(self.frame, self.out_frame)
        self.frame = None
        return self.out_frame


def copy_frame_props(src, dst):
    """Carry timestamps and colour description of a decoded frame to its undistorted copy."""
    dst.pts = src.pts
    if src.time_base is not None:
        dst.time_base = src.time_base
    for attr in ("colorspace", "color_range"):
        try:
            setattr(dst, attr, getattr(src, attr))
        except (AttributeError, ValueError, TypeError):
            pass
