"""`airgait subject`: the controller's model YAML for a subject of a body mass and height.

Writes ``config/airgait_model.yaml`` with the human segments of the subject (Winter's
table, shank with foot: :mod:`airgait_sim.subject.anthropometry`), the orthosis fitted
to the subject's link lengths (muscle rest lengths re-chosen, attachments kept), and a
``subject:`` section: the mean passive joints (Riener & Edrich) and the stance model
for the body-weight support (:mod:`airgait_control.model.subject`).

The stance choice is measured by ``airgait experiment --subjects`` (``couple`` against
``couple_fb``): the expected belt normal force is fed forward
(``subject.stance.feed_forward: true``), the belt friction is left to the feedback
(``friction_feed_forward: false``; see :mod:`airgait_control.model.subject` for why);
``--stance-feedback-only`` writes the other choice.
"""

import os

#: Exit status for input the tool refuses.
EXIT_BAD_INPUT = 2


def write_subject_model(out, mass_kg, height_m, support, *, feed_forward=True, base_model=None):
    """Write the model YAML for a subject; return the mapping written."""
    import yaml

    from airgait_common.config_files import config_dir
    from airgait_control.model.params import model_from_dict, read_yaml
    from airgait_sim.subject.anthropometry import BodySize
    from airgait_sim.subject.model import controller_model

    base_path = base_model or os.path.join(config_dir(), 'airgait_model.yaml')
    base = read_yaml(base_path)
    cfg = controller_model(BodySize(mass_kg, height_m), support, base)
    cfg['subject']['stance']['feed_forward'] = bool(feed_forward)
    fit = base.get('pam_fit')
    if isinstance(fit, dict) and set(fit) == {'file'}:
        src = os.path.join(os.path.dirname(os.path.abspath(base_path)), fit['file'])
        cfg['pam_fit'] = {'file': os.path.relpath(src, os.path.dirname(os.path.abspath(out)))}
        model_from_dict(cfg, os.path.dirname(os.path.abspath(out)))  # it loads, or raise
    with open(out, 'w', encoding='utf-8') as handle:
        handle.write(
            f'# Written by `airgait subject --mass-kg {mass_kg:g} --height-m '
            f'{height_m:g} --bws {support:g}`.\n# Human segments: Winter, '
            '"Biomechanics and Motor Control of Human Movement", 4th ed. (2009), '
            'Table 4.1\n# (shank = "leg and foot"); passive joints: Riener & '
            'Edrich (1999), J. Biomech. 32:539-544.\n'
        )
        yaml.safe_dump(cfg, handle, sort_keys=False)
    return cfg


def main(args):
    """Entry point of ``airgait subject``."""
    from airgait_common.errors import ConfigError

    out = args.out or 'subject.yaml'
    try:
        write_subject_model(
            out, args.mass_kg, args.height_m, args.bws, feed_forward=not args.stance_feedback_only
        )
    except ConfigError as exc:
        print(f'airgait subject: {exc}')
        return EXIT_BAD_INPUT
    print(
        f'airgait subject: wrote {out} ({args.mass_kg:g} kg, {args.height_m:g} m, '
        f'{100 * args.bws:g} % body-weight support)'
    )
    return 0


def add_arguments(parser):
    """The options of ``airgait subject``."""
    parser.add_argument('--mass-kg', type=float, required=True, help='body mass, kg')
    parser.add_argument('--height-m', type=float, required=True, help='body height, m')
    parser.add_argument(
        '--bws', type=float, default=0.5, help='body-weight support fraction 0..1 (default 0.5)'
    )
    parser.add_argument('--out', help='YAML to write (default subject.yaml)')
    parser.add_argument(
        '--stance-feedback-only',
        action='store_true',
        help='do not feed the expected belt force forward in stance',
    )
