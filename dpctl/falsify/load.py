"""Loading falsification and envelope files: validation with positions, then the checks that
every candidate the file can generate at its extremes is a valid scenario (so a file that loads
runs)."""

from __future__ import annotations

from pathlib import Path

from dpctl.falsify.adversary import check_adversary
from dpctl.falsify.envelope import check_envelope
from dpctl.falsify.models import EnvelopeFile, FalsifyFile, Loaded, load_kind
from dpctl.scenario.loader import read_text


def falsify_from_text(text: str, file: str = "<string>", base_dir: Path | None = None
                      ) -> Loaded:
    """Validate falsification YAML text (the adversary's corners are valid scenarios)."""
    loaded = load_kind("falsify", FalsifyFile, text, file, base_dir)
    check_adversary(loaded)
    return loaded


def envelope_from_text(text: str, file: str = "<string>", base_dir: Path | None = None
                       ) -> Loaded:
    """Validate envelope YAML text (every axis value at both ends of the limit is valid)."""
    loaded = load_kind("envelope", EnvelopeFile, text, file, base_dir)
    check_envelope(loaded)
    return loaded


def load_falsify(path: str | Path) -> Loaded:
    """Load and validate a falsification file."""
    p = Path(path)
    return falsify_from_text(read_text(p), str(p))


def load_envelope(path: str | Path) -> Loaded:
    """Load and validate an envelope file."""
    p = Path(path)
    return envelope_from_text(read_text(p), str(p))
