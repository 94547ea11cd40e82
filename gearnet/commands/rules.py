"""``gearnet rules CHECKPOINT``: print an ANFIS checkpoint's rules in words."""

from __future__ import annotations

import pathlib


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "rules",
        help="print the fuzzy rules of a trained ANFIS checkpoint",
        description="Print the rules of an ANFIS checkpoint (a Lightning .ckpt written by "
        "gearnet's training) in words, with MF centres/widths in the features' units and the "
        "consequent coefficients.",
    )
    p.add_argument("checkpoint", help="path to the .ckpt file")
    p.add_argument("--max-rules", type=int, default=None, help="print at most this many rules")


def run(args) -> int:
    from gearnet.deploy.checkpoints import safe_load_checkpoint
    from gearnet.models.rules_text import format_rules

    path = pathlib.Path(args.checkpoint)
    ckpt = safe_load_checkpoint(path)  # weights_only with an allow-list: never runs code from the file
    if not isinstance(ckpt, dict) or "gearnet" not in ckpt:
        raise ValueError(f"checkpoint: {path} has no 'gearnet' entry (not a gearnet ANFIS checkpoint)")
    if "signal_model" in ckpt["gearnet"]:  # model=cnn_anfis: named learned features, then the rules
        from gearnet.models.feature_naming import format_signal_rules

        if args.max_rules is not None and args.max_rules < 1:
            raise ValueError(f"--max-rules: got {args.max_rules}; expected >= 1")
        print(format_signal_rules(ckpt["gearnet"], max_rules=args.max_rules))
        return 0
    if "anfis" not in ckpt["gearnet"]:
        model = (ckpt["gearnet"].get("sklearn") or {}).get("class", "non-ANFIS")
        raise ValueError(f"checkpoint: {path} holds a {model} model; rules exist for ANFIS checkpoints only")
    if args.max_rules is not None and args.max_rules < 1:
        raise ValueError(f"--max-rules: got {args.max_rules}; expected >= 1")
    print(format_rules(ckpt["gearnet"], max_rules=args.max_rules))
    return 0
