"""The station: what a procedure is handed (resource manager, addresses, clock, operator).

A procedure never knows whether its instruments are real or simulated: :meth:`Station.virtual`
opens the virtual rig (``simulators.open_rig``), :meth:`Station.visa` real instruments at VISA
addresses (a 33500B-family generator and an InfiniiVision scope, the sensors' wiring from a
TOML station file, :func:`instruments.load_station`), and :func:`check_identity` checks,
before anything moves, that each address answers its role's commands.
"""

import json
from dataclasses import dataclass, field

import pyvisa

import simulators
from analysis import paper
from analysis.models import GRANULAR_DEFAULTS
from instruments import InstrumentError, TransmitterScaling, load_station
from shaker_daq.clock import WallClock
from simulators.media import EmptyMedium

__all__ = ["Station", "IdentityError", "check_identity"]


class IdentityError(RuntimeError):
    """An address answers nothing, or not the commands its role needs (swapped addresses?)."""


#: A query of each role's own command set, sent after ``*IDN?`` to check the wiring.
_PROBES = {"generator": ("SOUR1:FREQ?", "frequency of channel 1"),
           "scope": (":TIM:RANG?", "timebase range")}


def check_identity(inst, role):
    """Check that `inst` answers ``*IDN?`` and a query of its `role`'s command set.

    Stale errors left in its queue by an earlier session are read and dropped first. Returns
    the identity string; raises :class:`IdentityError` saying what to check.
    """
    where = f"the {role} at {inst.address}"
    try:
        inst.drain_errors()
        idn = inst.idn
    except InstrumentError as exc:  # pragma: no cover - an unparsable queue
        raise IdentityError(f"{where} does not answer SYST:ERR? ({exc}).") from exc
    except Exception as exc:  # noqa: BLE001 - pyvisa I/O errors of any kind
        raise IdentityError(f"{where} does not answer *IDN? ({exc}); check the address, "
                            "the cable and that the instrument is on.") from exc
    if not idn:
        raise IdentityError(f"no instrument answered *IDN? at {inst.address} (empty reply); "
                            f"check --{role} and the VISA library.")
    command, what = _PROBES[role]
    try:
        float(inst.query(command))
        errors = inst.drain_errors()
    except Exception as exc:  # noqa: BLE001
        errors = [(0, str(exc))]
    if errors:
        text = "; ".join(f"{c},{m}" if c else m for c, m in errors)
        raise IdentityError(
            f"{where} ({idn}) does not answer the {role}'s {command} ({what}): {text}. "
            "Wrong address, or are --generator and --scope swapped?")
    return idn


@dataclass
class Station:
    """The rig as a procedure sees it: resource manager, addresses, clock, operator.

    Parameters
    ----------
    resource_manager : pyvisa.ResourceManager
        Opens the addresses (real VISA library or the virtual rig's).
    addresses : dict
        At least ``"generator"`` and ``"scope"``.
    clock : object
        ``.time()`` and ``.sleep(s)``: :class:`shaker_daq.clock.WallClock` or the virtual one.
    operator : callable, optional
        ``operator(action)`` with action ``"empty"`` (empty the cup and the bar's cavity),
        ``"fill"`` (fill them with the sample) or ``"swap:<source>"`` (put the salt solution
        or desiccant `source` in the glove box). Defaults to doing nothing.
    info : dict
        How to reopen this station (stored in the file, used by :func:`resume`):
        ``{"kind": "virtual", "scene", "seed", "params"}`` or ``{"kind": "visa", ...}``.
    sensors : dict, optional
        Scope input wiring (name -> :class:`instruments.ScopeSensor`) from the station file;
        None: :data:`instruments.DEFAULT_SCOPE_SENSORS`.
    transmitter : instruments.TransmitterScaling, optional
        The hygrometer's calibration (station file ``[transmitter]``); None: the default
        0–100 %RH and −40…+80 °C over 0–1 V, which is also the virtual transmitter's.
    """

    resource_manager: object
    addresses: dict
    clock: object
    operator: object = None
    info: dict = field(default_factory=dict)
    rig: object = None
    sample: dict = field(default_factory=dict)
    sensors: dict | None = None
    transmitter: TransmitterScaling | None = None

    @classmethod
    def virtual(cls, scene="granular", seed=0, **params):
        """Open the virtual rig (``simulators.open_rig``); the operator sets the lab's medium."""
        rig = simulators.open_rig(scene=scene, seed=seed, **params)
        lab = rig.lab
        filled = getattr(lab, "medium", None)

        def operator(action):
            if action == "empty":
                lab.set_medium(EmptyMedium())
            elif action == "fill":
                lab.set_medium(filled if filled is not None else EmptyMedium())
            elif action.startswith("swap:"):
                pass  # the virtual glove box follows its schedule by itself
            else:
                raise ValueError(f"unknown operator action {action!r}; use 'empty' or 'fill'.")

        sample = _describe_medium(filled, scene)
        info = {"kind": "virtual", "scene": scene, "seed": int(seed),
                "params": json.loads(json.dumps(params, default=str))}
        return cls(rig.resource_manager, dict(rig.addresses), rig.clock, operator, info, rig,
                   sample)

    @classmethod
    def visa(cls, generator=None, scope=None, visa_library="", operator=None, station=None,
             dmm_humidity=None, dmm_temperature=None):
        """Real instruments at VISA `generator` and `scope` addresses, the wall clock.

        Parameters
        ----------
        generator, scope : str, optional
            VISA resource names (e.g. ``"TCPIP0::192.168.1.20::inst0::INSTR"``); default the
            station file's.
        visa_library : str
            pyvisa library: ``""`` (the system's VISA), ``"@py"`` (pyvisa-py) or
            ``"rig.yaml@sim"`` (plain pyvisa-sim serving a YAML, for dry runs).
        operator : callable, optional
            ``operator(action)`` asked to ``"empty"`` or ``"fill"`` the cup.
        station : str or Path, optional
            TOML station file (:func:`instruments.load_station`): addresses and the sensors'
            sensitivities and conditioner gains (default: the virtual rig's wiring), and for
            the glove-box campaign the DMMs' addresses and the transmitter's scaling.
        dmm_humidity, dmm_temperature : str, optional
            VISA addresses of the DMMs on the hygrometer's outputs (default the station
            file's; give both or neither).

        Raises
        ------
        ValueError
            An address is empty or the same for both, the station file is bad, or the VISA
            library cannot be loaded (the message says which and why). Nothing is opened
            until a procedure runs.
        """
        sensors = transmitter = None
        if station is not None:
            loaded = load_station(station)
            generator = generator or loaded.generator
            scope = scope or loaded.scope
            sensors, transmitter = loaded.sensors, loaded.transmitter
            dmm_humidity = dmm_humidity or loaded.dmm_humidity
            dmm_temperature = dmm_temperature or loaded.dmm_temperature
        for name, value in (("generator", generator), ("scope", scope)):
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"`{name}` must be a VISA resource name, got {value!r}.")
        if generator == scope:
            raise ValueError(f"`generator` and `scope` are the same address "
                             f"{generator!r}; give each instrument its own.")
        dmms = {"dmm_humidity": dmm_humidity, "dmm_temperature": dmm_temperature}
        if any(dmms.values()):
            for name, value in dmms.items():
                if not isinstance(value, str) or not value.strip():
                    raise ValueError(f"`{name}` must be a VISA resource name (the hygrometer "
                                     f"needs both DMMs), got {value!r}.")
            taken = {generator, scope}
            if dmm_humidity == dmm_temperature or taken & set(dmms.values()):
                raise ValueError("the hygrometer's DMMs need their own addresses, apart from "
                                 f"each other and the generator's and scope's; got {dmms}.")
        if not isinstance(visa_library, str):
            raise ValueError(f"`visa_library` must be a string, got {visa_library!r}.")
        try:
            rm = pyvisa.ResourceManager(visa_library) if visa_library \
                else pyvisa.ResourceManager()
        except Exception as exc:  # noqa: BLE001 - pyvisa raises OSError, ValueError, ...
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            if isinstance(exc, FileNotFoundError) and visa_library.endswith("@sim"):
                first = f"no such file {visa_library[:-4]!r}"
            raise ValueError(
                f"cannot load the VISA library {visa_library or '(system default)'!r}: "
                f"{type(exc).__name__}: {first[:300]}. Use '' for the system VISA, '@py' for "
                "pyvisa-py or 'FILE.yaml@sim' for pyvisa-sim.") from None
        info = {"kind": "visa", "generator": generator, "scope": scope,
                "visa_library": visa_library,
                "station": None if station is None else str(station)}
        addresses = {"generator": generator, "scope": scope}
        if dmm_humidity:
            info.update(dmms)
            addresses.update(dmms)
        return cls(rm, addresses, WallClock(), operator, info, sensors=sensors,
                   transmitter=transmitter)

    @classmethod
    def from_info(cls, info, operator=None):
        """Reopen a station from its stored :attr:`info`; a real rig's gets `operator` (the
        prompts to empty, fill or swap), the virtual rig keeps its own."""
        kind = info.get("kind")
        if kind == "virtual":
            return cls.virtual(info.get("scene", "granular"), info.get("seed", 0),
                               **info.get("params", {}))
        if kind == "visa":
            return cls.visa(info["generator"], info.get("scope", info.get("acquisition")),
                            info.get("visa_library", ""), operator=operator,
                            station=info.get("station"),
                            dmm_humidity=info.get("dmm_humidity"),
                            dmm_temperature=info.get("dmm_temperature"))
        raise ValueError(f"cannot reopen a station of kind {kind!r}; give one explicitly.")

    def describe(self):
        """Snapshot of the virtual lab's model parameters (None on a real rig)."""
        lab = getattr(self.rig, "lab", None)
        if lab is not None and hasattr(lab, "describe"):
            try:
                return lab.describe()
            except Exception:  # noqa: BLE001 - a snapshot must not stop a run
                return None
        return None

    def act(self, action):
        """Ask the operator to ``"empty"`` or ``"fill"`` the cup and the bar's cavity."""
        if self.operator is not None:
            self.operator(action)

    def close(self):
        if self.rig is not None and hasattr(self.rig, "close"):
            self.rig.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _describe_medium(medium, scene):
    """NXsample fields of a virtual-rig medium (what the operator would write down)."""
    name = getattr(medium, "name", scene)
    sample = {"name": f"{scene}: {name}", "medium": type(medium).__name__}
    if getattr(medium, "static_mass", None) is not None:
        sample["mass"] = float(medium.static_mass)
    params = dict(getattr(medium, "params", {}) or {})
    height = getattr(medium, "fill_height", None) or params.get("height")
    if height is None and scene.startswith("granular"):
        height = GRANULAR_DEFAULTS["height"]
    if height is not None:
        sample["fill_height"] = float(height)
    if scene.startswith("granular"):
        sample["grain_mass"] = paper.TUNGSTEN_GRAIN_MASS
        preset = getattr(medium, "preset", None)
        sample["preparation_protocol"] = {
            "compacted": "mechanical compaction (press and plunger)",
            "tapped": "tapping"}.get(preset, f"virtual rig scene {scene}")
        if params:
            sample["model_parameters"] = json.dumps(params)
    else:
        sample["preparation_protocol"] = f"virtual rig scene {scene}"
    for key, out in (("humidity", "relative_humidity"), ("temperature_c", "temperature")):
        if getattr(medium, key, None) is not None:
            sample[out] = float(getattr(medium, key))
    return sample


