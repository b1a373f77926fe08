"""Segment parameters of a subject from body mass and height (Winter's anthropometric table).

Winter D.A., "Biomechanics and Motor Control of Human Movement", 4th ed. (2009), Table 4.1
(segment mass fractions, centre-of-mass locations and radii of gyration, after Dempster)
and Fig. 4.1 (segment lengths as fractions of the height H, after Drillis & Contini):

==============  ==========  ===================  ===============  ====================
segment         length / H  mass / body mass     COM / length     radius of gyration /
                                                 (from proximal)  length, about COM
==============  ==========  ===================  ===============  ====================
thigh           0.245       0.100                0.433            0.323
leg (shank)     0.246       0.0465               0.433            0.302
foot            -           0.0145               -                -
leg and foot    0.246       0.061                0.606            0.416
==============  ==========  ===================  ===============  ====================

The orthosis moves the thigh and the shank with the foot (no ankle joint), so the
subject's distal link is Winter's "leg and foot" row, knee to medial malleolus.

The table comes from cadaver and population studies of adults; this module accepts the
range it is used for here: body mass 40-130 kg, height 1.45-2.05 m, body-mass index
15-40 kg/m² (:data:`VALID_RANGE`).  Outside it the fractions are extrapolation and the
functions refuse.
"""

from dataclasses import dataclass

from airgait_common.errors import ConfigError
from airgait_control.model.dynamics import Segment

#: Winter Table 4.1 / Fig. 4.1 rows: (length / H, mass / M, COM / length, rho / length).
WINTER_THIGH = (0.245, 0.100, 0.433, 0.323)
WINTER_LEG = (0.246, 0.0465, 0.433, 0.302)
WINTER_FOOT_MASS = 0.0145
WINTER_LEG_AND_FOOT = (0.246, 0.061, 0.606, 0.416)

#: Accepted body size: (low, high) per quantity.
VALID_RANGE = {'mass_kg': (40.0, 130.0), 'height_m': (1.45, 2.05), 'bmi_kg_m2': (15.0, 40.0)}


@dataclass(frozen=True)
class BodySize:
    """Body mass (kg) and height (m) of a subject, checked against :data:`VALID_RANGE`."""

    mass_kg: float
    height_m: float

    def __post_init__(self):
        for name in ('mass_kg', 'height_m'):
            value = getattr(self, name)
            lo, hi = VALID_RANGE[name]
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ConfigError(
                    f"body.{name}: {value!r} is outside the range of Winter's "
                    f'anthropometric table as used here ({lo:g}-{hi:g})'
                )
        bmi = self.mass_kg / self.height_m**2
        lo, hi = VALID_RANGE['bmi_kg_m2']
        if not lo <= bmi <= hi:
            raise ConfigError(
                f'body: body-mass index {bmi:.1f} kg/m^2 is outside the range of '
                f"Winter's anthropometric table as used here ({lo:g}-{hi:g})"
            )


def _segment(row, body):
    length = row[0] * body.height_m
    mass = row[1] * body.mass_kg
    return Segment(
        length_m=length,
        mass_kg=mass,
        com_m=row[2] * length,
        inertia_com_kgm2=mass * (row[3] * length) ** 2,
    )


def thigh_segment(body):
    """The subject's thigh (hip to knee) as a :class:`Segment`."""
    return _segment(WINTER_THIGH, body)


def shank_segment(body, with_foot=True):
    """The subject's shank (knee to ankle), with the foot lumped in by default."""
    return _segment(WINTER_LEG_AND_FOOT if with_foot else WINTER_LEG, body)


@dataclass(frozen=True)
class SegmentDeviation:
    """An individual's departure from the table: multipliers of mass, COM and inertia."""

    thigh_mass: float = 1.0
    thigh_com: float = 1.0
    thigh_inertia: float = 1.0
    shank_mass: float = 1.0
    shank_com: float = 1.0
    shank_inertia: float = 1.0

    @classmethod
    def from_dict(cls, cfg, where='segment_deviation'):
        """Read multipliers (each in [0.5, 1.5], default 1)."""
        from airgait_common.errors import get_number

        fields = cls.__dataclass_fields__
        unknown = sorted(str(k) for k in cfg if k not in fields)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(fields))})'
            )
        return cls(
            **{k: get_number(cfg, k, where, minimum=0.5, maximum=1.5, default=1.0) for k in fields}
        )

    def apply(self, thigh, shank):
        """The deviated ``(thigh, shank)`` segments."""

        def dev(seg, m, c, i):
            return Segment(
                seg.length_m,
                seg.mass_kg * m,
                min(seg.com_m * c, seg.length_m),
                seg.inertia_com_kgm2 * i,
            )

        return (
            dev(thigh, self.thigh_mass, self.thigh_com, self.thigh_inertia),
            dev(shank, self.shank_mass, self.shank_com, self.shank_inertia),
        )
