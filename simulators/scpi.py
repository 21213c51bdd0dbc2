"""SCPI program messages as the standard (SCPI-99 vol. 1, IEEE 488.2 §7) describes them.

- A header pattern names each node once in mixed case, the short form in capitals
  (``FREQuency``); ``[...]`` marks an optional node, ``#`` a numeric suffix (a channel, 1 when
  omitted): ``"[SOURce#:]VOLTage[:LEVel][:IMMediate][:AMPLitude]"``. A node matches its short
  or its long form, in any case, and nothing in between.
- A program message is ``;``-separated commands; each command after the first is resolved
  relative to the *header path* of the one before (its header without the last node), a
  leading ``:`` returns to the root, and common (``*``) commands leave the path alone
  (SCPI-99 §6.2.4): ``SOUR2:FREQ 1234;VOLT 0.3`` sets channel 2's amplitude.
- Parameters: numbers with an optional unit suffix and SI prefix (``1.5 KHZ``, ``200 MV``;
  ``MHZ`` and ``MOHM`` are mega, SCPI-99 §7.7.3), ``MINimum``/``MAXimum``/``DEFault``,
  ``INFinity``/``NAN``, booleans ``ON``/``OFF``/``1``/``0``, quoted strings, character data
  and IEEE 488.2 definite-length blocks.

Replies: :func:`format_real` gives the 33500B's ``+1.000000000000000E+03``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["ScpiError", "Header", "parse_message", "split_parameters", "parse_number",
           "parse_bool", "format_real", "format_int", "Command", "NUMBER_RE", "SUFFIX_SCALES"]


class ScpiError(Exception):
    """A SCPI error to queue: ``code`` (e.g. -222) and its standard message."""

    def __init__(self, code: int, message: str):
        super().__init__(f'{code},"{message}"')
        self.code = code
        self.message = message


_NODE_SPEC = re.compile(r"^([A-Z*]+)([a-z]*)(#?)(\??)$")
_NODE_TEXT = re.compile(r"^([A-Za-z_*][A-Za-z_]*?)(\d*)$")

#: SI prefixes of a unit suffix (SCPI-99 §7.7.3); 'MA' is mega, 'M' milli.
SUFFIX_SCALES = {"EX": 1e18, "PE": 1e15, "T": 1e12, "G": 1e9, "MA": 1e6, "K": 1e3, "": 1.0,
                 "M": 1e-3, "U": 1e-6, "N": 1e-9, "P": 1e-12, "F": 1e-15, "A": 1e-18}
#: Units whose 'M' prefix means mega by convention (SCPI-99 §7.7.3.2).
_MEGA_UNITS = ("HZ", "OHM")

#: SCPI's reply values for infinity and not-a-number (SCPI-99 §7.2.1.5).
INF_VALUE, NAN_VALUE = 9.9e37, 9.91e37

NUMBER_RE = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*([A-Za-z%]*)$")


@dataclass(frozen=True)
class _Node:
    short: str
    long: str
    optional: bool
    numbered: bool

    def match(self, word: str, digits: str):
        """The suffix number (or 0 for none) if (`word`, `digits`) name this node, else None."""
        if word != self.short and word != self.long:
            return None
        if digits and not self.numbered:
            return None
        return int(digits) if digits else 0


def split_node(text: str):
    """``"sour2"`` -> ``("SOUR", "2")``; None if `text` is not a header node."""
    m = _NODE_TEXT.match(text)
    return None if m is None else (m.group(1).upper(), m.group(2))


class Header:
    """A header pattern (see the module doc) matched against parsed header nodes."""

    def __init__(self, pattern: str):
        self.pattern = pattern
        self.query = pattern.endswith("?")
        body = pattern[:-1] if self.query else pattern
        self.common = body.startswith("*")
        nodes = []
        # split on ':' outside brackets: "[SOURce#:]FREQuency[:CW]" -> tokens with flags
        for token in re.findall(r"\[[^\]]*\]|[^:\[\]]+", body):
            optional = token.startswith("[")
            name = token.strip("[]:")
            m = _NODE_SPEC.match(name)
            if m is None:
                raise ValueError(f"bad header pattern {pattern!r} at {name!r}")
            short, rest, hashmark, _ = m.groups()
            nodes.append(_Node(short, (short + rest).upper(), optional, bool(hashmark)))
        self.nodes = tuple(nodes)
        self.numbered = any(n.numbered for n in nodes)

    @property
    def first_words(self) -> set:
        """Words the first node of a matching command can be (optional nodes skipped)."""
        words = set()
        for node in self.nodes:
            words |= {node.short, node.long}
            if not node.optional:
                break
        return words

    def match(self, nodes: list):
        """Suffix numbers of the numbered nodes (in order) if `nodes` ((word, digits) pairs,
        from :func:`split_node`) match, else None."""
        return self._match(0, nodes, 0, ())

    def _match(self, i, texts, j, numbers):
        if i == len(self.nodes):
            return numbers if j == len(texts) else None
        node = self.nodes[i]
        if j < len(texts):
            n = node.match(*texts[j])
            if n is not None:
                got = self._match(i + 1, texts, j + 1,
                                  numbers + ((n,) if node.numbered else ()))
                if got is not None:
                    return got
        if node.optional:
            return self._match(i + 1, texts, j, numbers + ((0,) if node.numbered else ()))
        return None

    def __repr__(self):
        return f"Header({self.pattern!r})"


@dataclass
class Command:
    """One parsed command of a program message."""

    nodes: list          # header nodes, absolute (the path applied): (WORD, digits) pairs
    query: bool
    common: bool
    parameters: str      # raw parameter text (split with split_parameters)
    text: str            # the command as received (for the transcript / errors)


def _split_commands(message: str) -> list[str]:
    """Split on ';' outside quotes and blocks."""
    if not any(c in message for c in "\"'#"):
        return message.split(";")
    out, start, i, n = [], 0, 0, len(message)
    quote = None
    while i < n:
        c = message[i]
        if quote:
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "#" and i + 1 < n and message[i + 1].isdigit() and message[i + 1] != "0":
            digits = int(message[i + 1])
            try:
                length = int(message[i + 2:i + 2 + digits])
            except ValueError:
                length = 0
            i += 2 + digits + length
            continue
        elif c == ";":
            out.append(message[start:i])
            start = i + 1
        i += 1
    out.append(message[start:])
    return out


def _error_at(code, message, text):
    err = ScpiError(code, message)
    err.text = text
    return err


def parse_message(message: str) -> list:
    """Commands of one program message, each a :class:`Command` or a :class:`ScpiError`.

    The header path rule is applied here: every command's nodes are absolute.
    """
    out = []
    path: list[str] = []
    for raw in _split_commands(message):
        text = raw.strip()
        if not text:
            continue
        head, _, params = text.partition(" ")
        # a header ends at the first whitespace; tabs count too
        if "\t" in head:
            head, _, more = head.partition("\t")
            params = more + (" " + params if params else "")
        query = head.endswith("?")
        if query:
            head = head[:-1]
        if head.startswith("*"):
            word = head[1:]
            if not word.isalpha():
                out.append(_error_at(-113, "Undefined header", text))
                continue
            out.append(Command([(head.upper(), "")], query, True, params.strip(), text))
            continue
        absolute = head.startswith(":")
        nodes = [split_node(nd) for nd in head.lstrip(":").split(":")] if head.lstrip(":") \
            else []
        if not nodes or any(nd is None for nd in nodes):
            out.append(_error_at(-113 if nodes else -102, "Undefined header" if nodes
                                 else "Syntax error", text))
            path = []
            continue
        full = nodes if absolute else path + nodes
        path = full[:-1]
        out.append(Command(full, query, False, params.strip(), text))
    return out


def split_parameters(text: str) -> list[str]:
    """Comma-separated parameters, quotes and blocks kept whole, whitespace stripped."""
    if not text.strip():
        return []
    if not any(c in text for c in "\"'#,"):
        return [text.strip()]
    out, start, i, n, quote = [], 0, 0, len(text), None
    while i < n:
        c = text[i]
        if quote:
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "#" and i + 1 < n and text[i + 1].isdigit() and text[i + 1] != "0":
            digits = int(text[i + 1])
            try:
                length = int(text[i + 2:i + 2 + digits])
            except ValueError:
                raise ScpiError(-161, "Invalid block data") from None
            i += 2 + digits + length
            continue
        elif c == ",":
            out.append(text[start:i].strip())
            start = i + 1
        i += 1
    if quote:
        raise ScpiError(-151, "Invalid string data")
    out.append(text[start:].strip())
    if any(p == "" for p in out):
        raise ScpiError(-109, "Missing parameter")
    return out


_KEYWORDS = {"MIN": "MIN", "MINIMUM": "MIN", "MAX": "MAX", "MAXIMUM": "MAX", "DEF": "DEF",
             "DEFAULT": "DEF"}
_SPECIAL = {"INF": math.inf, "INFINITY": math.inf, "NINF": -math.inf,
            "NINFINITY": -math.inf, "NAN": math.nan}


def parse_number(text: str, unit: str | None = None, *, keywords=True):
    """A numeric parameter: a float, or "MIN"/"MAX"/"DEF" (if `keywords`).

    `unit` is the base unit the command accepts as a suffix ("HZ", "V", "S", "DEG", "OHM",
    "PCT"); a suffix is only accepted with it. Raises :class:`ScpiError` (-104 data type,
    -131 invalid suffix, -120 numeric data error).
    """
    word = text.strip().upper()
    if keywords and word in _KEYWORDS:
        return _KEYWORDS[word]
    if word in _SPECIAL:
        return _SPECIAL[word]
    m = NUMBER_RE.match(text.strip())
    if m is None:
        if word[:1].isalpha() or word.startswith(('"', "'")):
            raise ScpiError(-104, "Data type error")
        raise ScpiError(-120, "Numeric data error")
    try:
        value = float(m.group(1))
    except ValueError:  # pragma: no cover - the regex admits floats only
        raise ScpiError(-120, "Numeric data error") from None
    suffix = m.group(2).upper()
    if not suffix:
        return value
    if unit is None or not suffix.endswith(unit):
        raise ScpiError(-131, "Invalid suffix")
    prefix = suffix[:-len(unit)]
    if prefix == "M" and unit in _MEGA_UNITS:
        return value * 1e6
    if prefix not in SUFFIX_SCALES:
        raise ScpiError(-131, "Invalid suffix")
    return value * SUFFIX_SCALES[prefix]


def parse_bool(text: str) -> bool:
    """``ON``/``OFF`` or a number (non-zero after rounding is true), SCPI-99 §7.3."""
    word = text.strip().upper()
    if word == "ON":
        return True
    if word == "OFF":
        return False
    if not NUMBER_RE.match(word):
        raise ScpiError(-224, "Illegal parameter value")
    value = parse_number(word, keywords=False)
    if not math.isfinite(value):
        raise ScpiError(-224, "Illegal parameter value")
    return round(value) != 0


def format_real(value: float) -> str:
    """The 33500B's real reply: ``+1.000000000000000E+03`` (16 significant digits)."""
    if math.isnan(value) or value == NAN_VALUE:
        return "+9.910000000000000E+37"
    if math.isinf(value) or abs(value) == INF_VALUE:
        return "+9.900000000000000E+37" if value > 0 else "-9.900000000000000E+37"
    return f"{value:+.15E}"


def format_int(value: int) -> str:
    """An integer reply (``+1``, SCPI NR1)."""
    return f"{int(value):+d}"
