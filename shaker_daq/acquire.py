"""One point's records: the per-record safety interlock, coherent averaging referred to the
drive's phase, and autorange — the part of :class:`shaker_daq.engine.Procedure` that talks to
the acquisition instrument (the :class:`instruments.recorder.Recorder` interface)."""

import numpy as np

from analysis.phasors import demodulate
from shaker_daq.control import Interlock

__all__ = ["PointAcquisition", "refer_to_drive", "SYNC_DRIVE", "ACCEL_CHANNELS",
           "DRIVE_MONITORS"]

#: Unit phasor of the drive in a record triggered by the generator's SYNC: SYNC rises at the
#: sine's phase 0, so v = (Vpp/2) sin ωt = Re[i (Vpp/2) e^(−iωt)] from the trigger.
SYNC_DRIVE = 1j
#: Channels the interlock watches: accelerations (peak, m/s²) and drive monitors (Vpp).
ACCEL_CHANNELS = ("accel_a", "accel_b", "accel_bar")
DRIVE_MONITORS = ("drive", "drive_bar")
#: Largest number of re-acquisitions for autorange at one point.
MAX_AUTORANGE = 4
#: Autorange: an overloaded channel is measured again at the largest range; when the smallest
#: range above HEADROOM × a record's peak (volts at the input) is REFIT_GAIN or more finer
#: than a channel's, the channel takes it and the point is measured again (a scope's
#: front-end noise and code steps scale with its range). A point's stored ranges are the
#: ones its records were taken at.
HEADROOM = 2.0
REFIT_GAIN = 2.0


def refer_to_drive(phasors, drive):
    """Phasors of one record referred to its drive phasor's phase: X·|D|/D.

    Referred to the drive, records at one frequency agree, so their average is coherent
    (noise falls as 1/√N) and ratios such as F/a (Eq. `def`) are unchanged. A record
    triggered by the generator's SYNC starts at the drive's phase 0, so `drive` is then
    :data:`SYNC_DRIVE` (a constant rotation) unless a drive monitor is cabled, whose phasor
    is used instead (a free-running record starts at any phase; the monitor's phase refers
    it). A drive that reads zero leaves the phasors as they are.
    """
    d = complex(drive)
    return phasors if d == 0 else phasors * (abs(d) / d)


class PointAcquisition:
    """Mixin of :class:`~shaker_daq.engine.Procedure`: acquire one averaged point.

    Uses the procedure's ``settings``, ``acquired_channels``, ``drive_channel`` and
    ``_safe_off(gen)``.
    """

    def _acquire(self, gen, acq, f_hz):
        """One averaged set of phasors at `f_hz`, with autorange; returns (phasors, over, rec).

        Each record is checked by the interlock (:meth:`_check_record`) and referred to the
        drive (:func:`refer_to_drive`: its monitor's phase if cabled, else the SYNC phase)
        before it is added, so that the average is coherent.
        """
        chans = self.acquired_channels
        ranges = acq.INPUT_RANGES  # the Recorder interface's ranges, volts peak
        ref = chans.index(self.drive_channel) if self.drive_channel in chans else None
        n_avg = self.settings.averages
        for attempt in range(MAX_AUTORANGE + 1):
            sums = np.zeros(len(chans), complex)
            over = dict.fromkeys(chans, False)
            rec = None
            for k in range(n_avg):
                rec = acq.acquire(chans)
                self._check_record(rec, f_hz, gen, k)
                x = demodulate(rec.t, np.vstack([rec.data[c] for c in chans]).astype(float),
                               f_hz)
                sums += refer_to_drive(x, SYNC_DRIVE if ref is None else x[ref])
                for c in chans:
                    over[c] = over[c] or bool(rec.overload.get(c, False))
            phasors = sums / n_avg
            bad = [c for c in chans if over[c]]
            if not self.settings.autorange or attempt == MAX_AUTORANGE:
                return phasors, over, rec
            if not bad:
                if self._range_down(acq, rec, ranges) == 1.0:
                    return phasors, over, rec
                continue  # much too coarse: measure this point again at the finer ranges
            # a clipped record hides its peak: measure again at the largest range, whose
            # record the range-down above then fits
            raised = False
            for c in bad:
                ch = acq.channels[c]
                if ch.range < ranges[-1] * (1 - 1e-9):
                    ch.range = ranges[-1]
                    raised = True
            if not raised:
                return phasors, over, rec
        return phasors, over, rec  # pragma: no cover

    def _range_down(self, acq, rec, ranges):
        """Lower each channel whose range is REFIT_GAIN or more above the smallest one above
        HEADROOM × the record's peak to that one; return the largest factor (1: none)."""
        gain = 1.0
        for c, x in rec.data.items():
            ch = acq.channels[c]
            peak_v = float(np.max(np.abs(x))) * ch.sensitivity
            fits = [r for r in ranges if r >= HEADROOM * peak_v]
            current = ch.range
            if fits and fits[0] * REFIT_GAIN <= current * (1 + 1e-9):
                ch.range = fits[0]
                gain = max(gain, current / fits[0])
        return gain

    def _check_record(self, rec, f_hz, gen, k):
        """Safety interlock on one record, before any averaging: the peak |x| of each
        acceleration channel against `max_accel`, the peak-to-peak of each drive monitor
        against `max_drive_vpp` (+5 %). Trips at the first record above a limit."""
        st = self.settings
        where = f"at {f_hz:g} Hz (record {k + 1} of {st.averages}); output off"
        for c in DRIVE_MONITORS:
            if c in rec.data:
                vpp = float(np.ptp(rec.data[c]))
                if vpp > st.max_drive_vpp * 1.05:
                    self._safe_off(gen)
                    raise Interlock(f"{c} monitor {vpp:.3g} Vpp > max_drive_vpp "
                                    f"{st.max_drive_vpp:g} Vpp {where}")
        for c in ACCEL_CHANNELS:
            if c in rec.data:
                peak = float(np.max(np.abs(rec.data[c])))
                if peak > st.max_accel:
                    self._safe_off(gen)
                    raise Interlock(f"{c} peak {peak:.3g} m/s^2 > max_accel "
                                    f"{st.max_accel:g} m/s^2 {where}")
