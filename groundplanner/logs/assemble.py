"""Streams a reader pulled out of a log -> one FlightLog (the conventions of model.py).

Each reader (ulog.py, dataflash.py, tlog.py) collects its format's series as they were logged,
each on its own clock and rate, and hands them to :func:`assemble`, which

1. checks that what calibration needs is there (battery voltage and current, a position, a
   motors-on interval) and raises InputError naming the file and the field when it is not;
2. keeps the motors-on span (first arm to last disarm) when the log says when the motors were on;
3. takes the battery samples as the time base (power is what calibration fits, and current is
   spiky: interpolating it onto another clock would smear it, whereas positions and velocities
   are smooth), keeping those inside the span covered by position fixes (never extrapolated);
4. sets the local ENU frame at the first valid fix (groundplanner.frame.LocalFrame) and
   interpolates position, ground velocity and wind linearly onto the time base.

Sign conventions of the inputs: ``wind_enu_mps`` is the velocity of the air mass over ground
(where the wind blows to), so air-relative velocity = ground velocity - wind; battery current is
positive when discharging (as MAVLink, ArduPilot and PX4 all log it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..frame import LocalFrame
from .model import FlightLog


MAX_FIX_GAP_S = 2.0     # a longer gap between fixes in flight is reported


@dataclass
class Streams:
    """What a reader found, as logged. Times are seconds on the log's own clock (any zero).

    pos_t_s (M,), lat_deg (M,), lon_deg (M,), amsl_m (M,): position fixes (NaN = no fix);
    vel_t_s (K,), vel_enu_mps (K, 3): ground velocity, or None to differentiate positions;
    bat_t_s (B,), voltage_v (B,), current_a (B,): battery (NaN = not reported);
    wind_t_s (W,), wind_enu_mps (W, 3): air-mass velocity over ground, or None;
    armed: list of (t_on_s, t_off_s) motors-on intervals, or None when the log does not say;
    series: extra per-sample series (name -> (t_s (S,), values (S,))) interpolated onto the
    time base into FlightLog.extra (e.g. "airspeed_mps").
    """

    pos_t_s: np.ndarray | None = None
    lat_deg: np.ndarray | None = None
    lon_deg: np.ndarray | None = None
    amsl_m: np.ndarray | None = None
    vel_t_s: np.ndarray | None = None
    vel_enu_mps: np.ndarray | None = None
    bat_t_s: np.ndarray | None = None
    voltage_v: np.ndarray | None = None
    current_a: np.ndarray | None = None
    wind_t_s: np.ndarray | None = None
    wind_enu_mps: np.ndarray | None = None
    armed: list[tuple[float, float]] | None = None
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    mission: list[dict] | None = None
    vehicle: str | None = None
    warnings: list[str] = field(default_factory=list)


def existing_log(path) -> tuple[Path, str]:
    """(Path, where) of a log file every reader opens; InputError naming it when it is not there."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such log file", where=str(path))
    return path, str(path)


def _arr(x) -> np.ndarray:
    return np.asarray([] if x is None else x, dtype=float)


def _sorted_unique(t: np.ndarray, *cols: np.ndarray):
    """Sort by time and drop repeated stamps (the first sample of a stamp is kept)."""
    t, idx = np.unique(t, return_index=True)
    return (t,) + tuple(c[idx] for c in cols)


def intervals_from_states(t_s, armed) -> list[tuple[float, float]]:
    """Motors-on intervals from a sequence of (time, armed?) observations, in time order. An
    interval still open at the last observation stays open (ends at +inf): the motors were on
    when the log stopped (a log cut in flight, or arming state logged only on change)."""
    out: list[tuple[float, float]] = []
    on = None
    for t, a in zip(t_s, armed):
        if a and on is None:
            on = float(t)
        elif not a and on is not None:
            out.append((on, float(t)))
            on = None
    if on is not None:
        out.append((on, float("inf")))
    return out


def assemble(source: str, s: Streams, *, what: dict[str, str]) -> FlightLog:
    """Build the FlightLog of ``source`` from ``s``. ``what`` names, for the error messages, the
    log fields each quantity comes from in this format: keys "battery", "current", "position",
    "armed" (e.g. {"battery": "BAT.Volt", ...})."""
    warnings = list(s.warnings)

    bt, volt, curr = _arr(s.bat_t_s), _arr(s.voltage_v), _arr(s.current_a)
    if bt.size == 0 or not np.isfinite(volt).any():
        raise InputError(f"the log has no battery voltage ({what['battery']})", where=source)
    if not (np.isfinite(volt) & np.isfinite(curr)).any():
        raise InputError(f"the log has no battery current ({what['current']})", where=source)
    bt, volt, curr = _sorted_unique(bt, volt, curr)

    pt, lat, lon, alt = _arr(s.pos_t_s), _arr(s.lat_deg), _arr(s.lon_deg), _arr(s.amsl_m)
    ok = np.isfinite(pt) & np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)
    if not ok.any():
        raise InputError(f"the log has no position fix ({what['position']})", where=source)
    pt, lat, lon, alt = _sorted_unique(pt[ok], lat[ok], lon[ok], alt[ok])

    if s.armed is None:
        warnings.append(f"the log does not say when the motors were on ({what['armed']}); "
                        "the whole log is taken")
        t_on, t_off = -np.inf, np.inf
    else:
        if not s.armed:
            raise InputError(f"the log has no motors-on interval: the vehicle never armed "
                             f"({what['armed']})", where=source)
        t_on, t_off = s.armed[0][0], s.armed[-1][1]

    on = (bt >= t_on) & (bt <= t_off)
    keep = on & (bt >= pt[0]) & (bt <= pt[-1])
    if not keep.any():
        raise InputError(f"no battery sample ({what['battery']}) falls in the motors-on span "
                         f"covered by position fixes ({what['position']})", where=source)
    left_out = bt[on & ~keep]
    if left_out.size:
        # the energy of those seconds is not in the FlightLog: say so
        before, after = left_out[left_out < pt[0]], left_out[left_out > pt[-1]]
        parts = []
        if before.size:
            parts.append(f"{pt[0] - before[0]:.1f} s before the first position fix")
        if after.size:
            parts.append(f"{after[-1] - pt[-1]:.1f} s after the last one")
        warnings.append(f"the motors-on span has battery samples {' and '.join(parts)}; "
                        "they are left out")
    bt, volt, curr = bt[keep], volt[keep], curr[keep]
    gaps = np.diff(pt[(pt >= bt[0]) & (pt <= bt[-1])])
    if gaps.size and gaps.max() > MAX_FIX_GAP_S:
        warnings.append(f"position fixes stop for up to {gaps.max():.1f} s in flight; positions "
                        "there are interpolated in a straight line")

    frame = LocalFrame(float(lat[0]), float(lon[0]), ground_elevation_m=float(alt[0]))
    x, y = frame.to_local(lat, lon)
    pos_fix = np.column_stack([np.asarray(x, float), np.asarray(y, float), alt - alt[0]])
    pos = np.column_stack([np.interp(bt, pt, pos_fix[:, k]) for k in range(3)])
    amsl = np.interp(bt, pt, alt)

    vt, venu = _arr(s.vel_t_s), np.asarray([] if s.vel_enu_mps is None else s.vel_enu_mps, float)
    if vt.size >= 1 and venu.shape == (vt.size, 3):
        good = np.isfinite(vt) & np.isfinite(venu).all(axis=1)
    else:
        good = np.zeros(0, bool)
    if good.any():
        vt, venu = _sorted_unique(vt[good], venu[good])
        vel = np.column_stack([np.interp(bt, vt, venu[:, k]) for k in range(3)])
        vel_source = "log"
    else:
        if pt.size < 2:
            raise InputError(f"one position fix ({what['position']}) and no logged velocity: "
                             "the ground velocity cannot be found", where=source)
        dfix = np.column_stack([np.gradient(pos_fix[:, k], pt) for k in range(3)])
        vel = np.column_stack([np.interp(bt, pt, dfix[:, k]) for k in range(3)])
        vel_source = "differentiated"

    air = None
    wt = _arr(s.wind_t_s)
    if wt.size and s.wind_enu_mps is not None:
        wenu = np.asarray(s.wind_enu_mps, float)
        good = np.isfinite(wt) & np.isfinite(wenu).all(axis=1)
        if good.any():
            wt, wenu = _sorted_unique(wt[good], wenu[good])
            wind = np.column_stack([np.interp(bt, wt, wenu[:, k]) for k in range(3)])
            air = vel - wind

    extra: dict = {"t0_log_s": float(bt[0])}
    for name, (st, sv) in s.series.items():
        st, sv = _arr(st), _arr(sv)
        good = np.isfinite(st) & np.isfinite(sv)
        if good.any():
            st, sv = _sorted_unique(st[good], sv[good])
            extra[name] = np.interp(bt, st, sv)
    if s.armed is not None:
        mask = np.zeros(bt.size, bool)
        for a, b in s.armed:
            mask |= (bt >= a) & (bt <= b)
        extra["armed"] = mask

    return FlightLog(
        source=source, t_s=bt - bt[0], pos_enu_m=pos, amsl_m=amsl, vel_enu_mps=vel,
        voltage_v=volt, current_a=curr,
        origin=(float(lat[0]), float(lon[0]), float(alt[0])), air_enu_mps=air,
        vel_source=vel_source, vehicle=s.vehicle, mission=s.mission, extra=extra,
        warnings=tuple(warnings),
    )
