"""The NeXus file of a prediction: the loaded bar's predicted and measured complex modes."""

import json

import h5py
import numpy as np

from shaker_daq import __version__
from shaker_daq.storage import _jsonable, _str

__all__ = ["write_modes_file", "read_modes_file", "is_prediction_file"]


def write_modes_file(path, prediction):
    """Write a :class:`~shaker_daq.prediction.Prediction` result as a NeXus file.

    NXdata ``predicted`` (default), ``measured`` and ``unresolved`` (modes the prediction
    found but could not resolve): Im f = −α/2π against Re f, with Q, α and the bar-like /
    grain-like mark of each mode, and ``f_hz_err``, ``q_err``, ``alpha_err`` (the
    uncertainties, :func:`analysis.loaded_bar.predict_modes`) when the modes carry them;
    the table and the whole result as JSON.
    """
    with h5py.File(path, "w") as h5:
        h5.attrs["default"] = "entry"
        h5.attrs["NX_class"] = "NXroot"
        h5.attrs["creator"] = f"shaker-daq {__version__}"
        entry = h5.create_group("entry")
        entry.attrs["NX_class"] = "NXentry"
        entry.attrs["status"] = "complete"
        entry.attrs["message"] = ""
        _str(entry, "title", "Prediction: loaded-bar complex modes from the cup's M̃ (§sec:timo)")
        _str(entry, "program_name", "shaker-daq", version=__version__)
        names = []
        for key in ("predicted", "measured", "unresolved"):
            rows = sorted(prediction.get(key) or [], key=lambda r: r["f_hz"])
            if not rows:
                continue
            names.append(key)
            nx = entry.create_group(key)
            nx.attrs["NX_class"] = "NXdata"
            nx.attrs["signal"] = "imag_f"
            nx.attrs["axes"] = "real_f"
            nx.attrs["real_f_indices"] = 0
            cols = {
                "real_f": ([r["f_hz"] for r in rows], "Hz", "Re f_R"),
                "imag_f": ([-r["alpha"] / (2 * np.pi) for r in rows], "Hz", "Im f_R = −α/2π"),
                "q": ([r["q"] for r in rows], "", "quality factor Q"),
                "alpha": ([r["alpha"] for r in rows], "1/s", "decay rate α"),
                "omega": ([complex(r["omega_real"], r["omega_imag"]) for r in rows], "rad/s",
                          "complex resonance ω_R"),
            }
            for key_, unit in (("f_hz", "Hz"), ("q", ""), ("alpha", "1/s")):
                if all(f"{key_}_err" in r for r in rows):
                    cols[f"{key_}_err"] = ([r[f"{key_}_err"] for r in rows], unit,
                                           f"uncertainty of {key_}")
            if "alpha_err" in cols:   # NeXus: uncertainties of the signal
                cols["imag_f_errors"] = ([r["alpha_err"] / (2 * np.pi) for r in rows], "Hz",
                                         "uncertainty of Im f_R")
            for name, (arr, units, long_name) in cols.items():
                ds = nx.create_dataset(name, data=np.asarray(arr))
                ds.attrs["units"] = units
                ds.attrs["long_name"] = long_name
            ds = nx.create_dataset("kind", data=[r.get("kind", "") for r in rows],
                                   dtype=h5py.string_dtype())
            ds.attrs["units"] = ""
            ds.attrs["long_name"] = "bar-like or grain-like"
        entry.attrs["default"] = names[0] if names else ""
        res = entry.create_group("results")
        res.attrs["NX_class"] = "NXcollection"
        for k in ("f0_hz", "q0", "hinge", "i1"):
            if k in prediction:
                ds = res.create_dataset(k, data=float(prediction[k]))
                ds.attrs["units"] = {"f0_hz": "Hz"}.get(k, "")
                ds.attrs["long_name"] = k
        _str(res, "table_json", json.dumps(_jsonable(prediction.get("table", []))))
        _str(res, "prediction_json", json.dumps(_jsonable(
            {k: v for k, v in prediction.items() if k != "table"})))
    return path


def is_prediction_file(path):
    try:
        with h5py.File(path, "r") as h5:
            entry = h5.get("entry")
            return (entry is not None and "points" not in entry
                    and "prediction_json" in entry.get("results", {}))
    except OSError:
        return False


def read_modes_file(path):
    """The summary of a prediction file (the form :func:`shaker_daq.report.analyze_file` gives)."""
    with h5py.File(path, "r") as h5:
        res = h5["entry"]["results"]
        pred = json.loads(res["prediction_json"].asstr()[()])
        table = json.loads(res["table_json"].asstr()[()])
    return {"file": str(path), "procedure": "Prediction", "status": "complete",
            "resonances": pred.get("predicted", []), "measured": pred.get("measured", []),
            "unresolved": pred.get("unresolved", []),
            "f0_hz": pred.get("f0_hz"), "q0": pred.get("q0"), "hinge": pred.get("hinge"),
            "i1": pred.get("i1"), "table": table}
