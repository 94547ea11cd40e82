"""`gearnet warmup` (the last step of `make setup`) leaves the numba kernels compiled."""

from __future__ import annotations

from gearnet.cli import main


def test_warmup_compiles_the_contact_solver_and_the_anfis_kernels(capsys):
    from gearnet.models.anfis.hybrid_fast import compiled_kernels
    from gearnet.physics.contact.fast import kernel_signatures

    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    assert "contact solver ready" in out and "ANFIS epoch kernels ready" in out and "gear-train solver ready" in out
    # the dispatchers hold a compiled (or cache-loaded) signature: later calls compile nothing
    assert kernel_signatures()
    from gearnet.physics.train.fast import train_kernel_signatures

    assert train_kernel_signatures()
    assert compiled_kernels(), "no ANFIS kernel was compiled"


def test_warmup_is_listed_in_the_help(capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["--help"])
    assert "warmup" in capsys.readouterr().out
