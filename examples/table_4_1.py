"""Cutkosky & Wright's Table 4-1: stiffness and deflections of two very soft rubber fingertip pads.

Their Section 4.3.1: square pads of 1 cm² and 4 cm², 0.5 cm thick, E = 250 N/cm²,
ν = 1/2, under a 4.0 N load; then the largest bending moment before the pad rolls and the torque
of complete torsional slip. Printed in the table's units (N/cm, N·cm, cm, rad); graspin works in
SI units. The paper prints 672 and 432 N·cm for the large pad (16 × its rounded 42 and 27) where
the formulas give 667 and 444, 0.15 rad where they give 0.144, and 1.7 N·cm where they give 1.78.

Run: python examples/table_4_1.py
"""

from graspin.contacts.soft_pad import SoftPad

N_PER_CM, NCM, CM = 100.0, 0.01, 0.01  # SI values of 1 N/cm, 1 N·cm, 1 cm
LOAD = 4.0  # [N]


def main() -> None:
    """Print Table 4-1 and the limits of Section 4.3.1."""
    pads = [
        # w = h = 1 cm, t = 0.5 cm, shear strength 4.0 N/cm² (μ = 1.0 at 4 N)
        SoftPad(young_modulus=250e4, poisson_ratio=0.5, width=1 * CM, thickness=0.5 * CM, mu=1.0),
        # w = h = 2 cm, t = 0.5 cm, shear strength 1.5 N/cm² (μ = 1.5 at 4 N)
        SoftPad(young_modulus=250e4, poisson_ratio=0.5, width=2 * CM, thickness=0.5 * CM, mu=1.5),
    ]
    small, large = pads
    print("Table 4-1: Soft fingertip deflections for 4.0 N load and 1 cm² and 4 cm² contact area")
    print(
        f"Fingertip material properties: E = {small.young_modulus / 1e4:.0f} N/cm², "
        f"nu = {small.poisson_ratio}, G = {small.shear_modulus / 1e4:.1f} N/cm²"
    )
    print(f"{'':44s}{'w = h = 1.0 cm, t = 0.5 cm':>28s}{'w = h = 2.0 cm, t = 0.5 cm':>28s}")
    k = [pad.stiffness_vector() for pad in pads]
    rows = [
        ("Kc11, Kc22", [x[0] / N_PER_CM for x in k], "N/cm", "{:.0f}"),
        ("deflection for 4.0 N shear force", [LOAD / x[0] / CM for x in k], "cm", "{:.3f}"),
        ("Kc33", [x[2] / N_PER_CM for x in k], "N/cm", "{:.0f}"),
        ("deflection for 4.0 N compressive force", [LOAD / x[2] / CM for x in k], "cm", "{:.3f}"),
        ("Kc44, Kc55", [x[3] / NCM for x in k], "Ncm", "{:.0f}"),
        (
            "rotational deflection for 4.0 N at 1.0 cm",
            [LOAD * CM / x[3] for x in k],
            "radian",
            "{:.3f}",
        ),
        ("Kc66", [x[5] / NCM for x in k], "Ncm", "{:.0f}"),
        (
            "torsional deflection for 4.0 Ncm torque",
            [LOAD * NCM / x[5] for x in k],
            "radian",
            "{:.3f}",
        ),
    ]
    for label, values, unit, fmt in rows:
        cells = "".join(f"{fmt.format(v) + ' ' + unit:>28s}" for v in values)
        print(f"{label:44s}{cells}")
    print()
    print("Largest bending moment without tension (w f_n / 6), f_n = 4.0 N:")
    for name, pad, paper in (("1 cm²", small, 0.67), ("4 cm²", large, 1.33)):
        moment = pad.rolling_moments(LOAD)[0] / NCM
        print(f"  {name}: {moment:.2f} Ncm  (Cutkosky & Wright: {paper})")
    print("Torque of complete torsional slip (4/3 of the onset at the periphery), f_n = 4.0 N:")
    for name, pad, paper in (("1 cm²", small, 1.7), ("4 cm²", large, 5.3)):
        print(
            f"  {name}: shear strength {pad.slip_stress(LOAD) / 1e4:.1f} N/cm², onset "
            f"{pad.torsion_slip_onset(LOAD) / NCM:.2f} Ncm, complete slip "
            f"{pad.torsion_slip_limit(LOAD) / NCM:.2f} Ncm  (Cutkosky & Wright: {paper})"
        )


if __name__ == "__main__":
    main()
