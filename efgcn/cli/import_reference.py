"""`efgcn import-reference`: a model in the authors' format into a bundle."""
from __future__ import annotations


def _import_reference(args) -> int:
    import json
    import sys

    from efgcn import import_reference as R
    from efgcn.bundle import load_bundle
    # a ReferenceImportError is a ValueError: main() prints it as `efgcn: error: ...`, exit 1
    imp = R.import_reference(args.config_dir, args.head_file, args.config, args.constants,
                             head_form=args.head_form, reversed_classes=args.reversed_classes,
                             head_zp=args.head_zp, polarity=args.polarity,
                             class_names=args.class_names.split(",") if args.class_names
                             else None)
    wrap = R.wrap_check(imp.params)
    for line in imp.notes:
        print(f"efgcn: note: {line}", file=sys.stderr)
    risky = R.wrap_summary(wrap)
    for line in risky:
        print(f"efgcn: warning: {line}", file=sys.stderr)
    if risky and not args.audit:
        print("efgcn: (a bound over all inputs; --audit EVENTS counts the messages that really "
              "leave the range)", file=sys.stderr)
    if risky and args.strict:
        raise R.ReferenceImportError("--strict and some neurons could wrap in the authors' "
                                     "arithmetic; no bundle written")
    out = R.write_bundle(imp, args.output, wrap)
    b = load_bundle(out)                     # what every consumer will read
    h = b.params.head
    print(f"wrote bundle {out}: configuration {b.cfg.name}, {b.classes} classes, head "
          f"{h.form} ({h.weight.shape[1]} inputs), polarity {b.manifest['polarity']['code']}")
    if not risky:
        print("saturation check: no message can leave the code range; our saturating "
              "arithmetic equals the authors' wrapping one on every input")
    if args.audit:
        from efgcn import events as E
        from efgcn.golden import pipeline
        ev, _ = E.read_events(args.audit, (b.cfg.sensor_w, b.cfg.sensor_h))
        res = R.audit_wrap(pipeline.run(b.cfg, b.params, events=ev))
        for r in res:
            print(f"audit {r['layer']}: {r['messages']} messages, {r['messages_out_of_range']} "
                  f"out of range ({r['values_below']} values < 0, {r['values_above']} above)")
        if args.audit_json:
            with open(args.audit_json, "w") as f:
                json.dump(res, f, indent=2)
    return 0


def register(sub) -> None:
    p = sub.add_parser("import-reference",
                       help="import a model in the authors' format (convN_param.mem, constants, "
                            "head) into a bundle (docs/import-reference.md)")
    p.add_argument("config_dir", metavar="CONFIG_DIR",
                   help="folder with conv2..5_param.mem (conv1_param.mem optional) and "
                        "reference-constants.json")
    p.add_argument("head_file", metavar="HEAD_FILE",
                   help="integer head weights: one row per input, one column per class")
    p.add_argument("-o", "--output", required=True, help="bundle folder to write")
    p.add_argument("--config", help="configuration preset (default: the constants file's)")
    p.add_argument("--constants",
                   help="constants file (default CONFIG_DIR/reference-constants.json)")
    p.add_argument("--head-form", dest="head_form", choices=["max4", "concat4", "paper", "demo"],
                   help="check the head form (it follows from the row count)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--reversed-classes", dest="reversed_classes", action="store_true",
                   default=None, help="column j is class C-1-j (the authors' demo head)")
    g.add_argument("--no-reversed-classes", dest="reversed_classes", action="store_false")
    p.add_argument("--head-zp", dest="head_zp", type=int,
                   help="zero point the head file subtracts (default: constants, else conv5's)")
    p.add_argument("--polarity", help="pm1, 01 or P0,P1 (overrides the constants file)")
    p.add_argument("--class-names", dest="class_names", help="comma-separated")
    p.add_argument("--strict", action="store_true",
                   help="refuse when saturation and wrap-around could differ")
    p.add_argument("--audit", metavar="EVENTS",
                   help="run the golden model on this event file and count out-of-range messages")
    p.add_argument("--audit-json", dest="audit_json", help="write the audit counts here")
    p.set_defaults(func=_import_reference)
