"""`gearnet warmup` (the last step of `make setup`) leaves the numba kernels compiled."""

from __future__ import annotations

from gearnet.cli import main


def test_warmup_compiles_the_contact_solver_and_the_anfis_kernels(capsys):
    from gearnet.models.anfis import _kernels
    from gearnet.physics.contact import fast as contact_fast

    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    assert "contact solver ready" in out and "ANFIS epoch kernels ready" in out
    # the dispatchers hold a compiled (or cache-loaded) signature: later calls compile nothing
    assert contact_fast._integrate.signatures
    compiled = [f for f in vars(_kernels).values() if hasattr(f, "signatures") and f.signatures]
    assert compiled, "no ANFIS kernel was compiled"


def test_warmup_is_listed_in_the_help(capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["--help"])
    assert "warmup" in capsys.readouterr().out
