"""``gearnet rules CHECKPOINT``: print an ANFIS checkpoint's rules in words."""

from __future__ import annotations

import pathlib

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    """Register ``gearnet rules`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    p = subparsers.add_parser(
        "rules",
        help="print the fuzzy rules of a trained ANFIS checkpoint",
        description="Print the rules of an ANFIS checkpoint (a Lightning .ckpt written by "
        "gearnet's training) in words, with MF centres/widths in the features' own units (mapped back "
        "through the checkpoint's feature scaling), each feature's training range and the consequent "
        "coefficients.",
    )
    p.add_argument("checkpoint", help="path to the .ckpt file")
    p.add_argument("--max-rules", type=int, default=None, help="print at most this many rules")


def run(args) -> int:
    """Run ``gearnet rules``: the rules of an ANFIS checkpoint in words, printed (for
    ``cnn_anfis``, the learned features named first).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        The exit status (0 on success).

    Raises
    ------
    ValueError
        For ``--max-rules`` below 1, or a checkpoint that holds no ANFIS model.
    """
    from gearnet.deploy.checkpoints import RULES_KEYS, load_checkpoint_payload
    from gearnet.models.anfis.rules_text import format_rules

    if args.max_rules is not None and args.max_rules < 1:
        raise ValueError(f"--max-rules: got {args.max_rules}; expected >= 1")
    path = pathlib.Path(args.checkpoint)
    # weights_only with an allow-list (never runs code from the file), then the metadata checked
    # as for predict and export
    payload = load_checkpoint_payload(path, RULES_KEYS)
    if "signal_model" in payload:  # model=cnn_anfis: named learned features, then the rules
        from gearnet.models.deep.feature_naming import format_signal_rules

        print(format_signal_rules(payload, max_rules=args.max_rules))
        return 0
    if "anfis" not in payload:
        model = (payload.get("sklearn") or {}).get("class", "non-ANFIS")
        raise ValueError(f"checkpoint: {path} holds a {model} model; rules exist for ANFIS checkpoints only")
    from gearnet.features.standardize import feature_units

    to_units, train_range = feature_units(payload)  # MFs in the features' own units
    print(format_rules(payload, max_rules=args.max_rules, to_units=to_units, train_range=train_range))
    return 0
