//! Unit tests of each section of the case format.

use super::*;
use crate::scene::*;

/// A small valid case; tests append or replace text in it.
const BASE: &str = r#"version = 1
gravity = [0, 0, -9.81]

[domain]
size = [0.02, 0.02, 0.1]
cells = [4, 4, 20]

[time]
end = 20
max_dt = 1e-3
"#;

const PARTICLES: &str = r#"
[[species]]
name = "glass"
density = 2500
size = { distribution = "fixed", diameter = "200 um" }

[walls]
normal_restitution = 0.3
tangential_restitution = 0.9
"#;

fn ok(text: &str) -> Scene {
    parse_case(text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn err(text: &str) -> String {
    match parse_case(text, "test.toml") {
        Ok(s) => panic!("parsed, expected an error: {s:?}"),
        Err(e) => e.to_string(),
    }
}

fn with(extra: &str) -> String {
    format!("{BASE}{extra}")
}

fn with_particles(extra: &str) -> String {
    format!("{BASE}{PARTICLES}{extra}")
}

fn assert_err(text: &str, parts: &[&str]) {
    let m = err(text);
    for p in parts {
        assert!(m.contains(p), "expected {p:?} in:\n{m}");
    }
}

#[test]
fn minimal_case_and_defaults() {
    let s = ok(BASE);
    assert_eq!(s.name, "test");
    assert_eq!(s.seed, 1);
    assert_eq!(s.gravity, [0.0, 0.0, -9.81]);
    assert_eq!(
        s.grid,
        GridSpec {
            origin: [0.0; 3],
            size: [0.02, 0.02, 0.1],
            cells: [4, 4, 20]
        }
    );
    assert_eq!(s.boundaries, [[Boundary::Wall; 2]; 3]);
    assert!(s.fluid.is_none() && s.stress.is_none());
    assert!(
        s.species.is_empty() && s.fills.is_empty() && s.solids.is_empty() && s.monitors.is_empty()
    );
    assert_eq!(s.drag.hindrance, Hindrance::GidaspowEttehadieh);
    assert_eq!(
        s.walls,
        WallSpec {
            normal_restitution: 1.0,
            tangential_restitution: 1.0
        }
    );
    assert_eq!(
        s.time,
        TimeSpec {
            end: 20.0,
            max_dt: 1e-3,
            cfl_fluid: 0.5,
            cfl_parcel: 0.3,
            pressure_tolerance: 1e-10,
            pressure_max_iterations: 2000
        }
    );
    assert_eq!(
        s.output,
        OutputSpec {
            interval: None,
            monitor_interval: None,
            checkpoint_interval: None,
            vtu: true,
            hdf5: true
        }
    );
}

#[test]
fn top_level_keys() {
    let s = ok(&BASE.replace(
        "version = 1",
        "version = 1\nname = \"my-case_2\"\nseed = 42",
    ));
    assert_eq!((s.name.as_str(), s.seed), ("my-case_2", 42));
    assert_err(
        &BASE.replace("version = 1", "version = 1\nname = \"a/b\""),
        &["`name`", "letters"],
    );
    assert_err(
        &BASE.replace("gravity = [0, 0, -9.81]\n", ""),
        &["missing field `gravity`"],
    );
    let s = ok(&BASE.replace("[0, 0, -9.81]", "[0, \"-9.81 m/s2\", 0]"));
    assert_eq!(s.gravity, [0.0, -9.81, 0.0]);
    assert_err(
        &BASE.replace("[0, 0, -9.81]", "[0, 0, \"9.81 m/s\"]"),
        &["`gravity[2]`", "wrong unit dimension"],
    );
    assert_err(
        &BASE.replace("[0, 0, -9.81]", "[0, -9.81]"),
        &["`gravity`", "invalid length 2"],
    );
    assert_err(&with("foo = 1\n"), &["`time.foo`", "unknown field `foo`"]);
    assert_err(
        &format!("bar = 3\n{BASE}"),
        &["test.toml:1:1", "`bar`", "unknown field `bar`"],
    );
}

#[test]
fn version_key() {
    assert_err(
        &BASE.replace("version = 1\n", ""),
        &["missing schema version", "supported versions: 1"],
    );
    assert_err(
        &BASE.replace("version = 1", "version = 3"),
        &["test.toml:1:11", "`version` = 3", "supported versions: 1"],
    );
    assert_err(
        &BASE.replace("version = 1", "version = \"1\""),
        &["`version`", "supported versions: 1"],
    );
    assert!(SUPPORTED_VERSIONS.contains(&1));
}

#[test]
fn domain_section() {
    let s = ok(&BASE.replace(
        "size = [0.02, 0.02, 0.1]",
        "origin = [\"-1 cm\", 0, 0]\nsize = [\"2 cm\", \"20 mm\", \"10 cm\"]",
    ));
    assert_eq!(s.grid.origin, [-0.01, 0.0, 0.0]);
    assert_eq!(s.grid.size, [0.02, 0.02, 0.1]);
    assert_err(
        &BASE.replace("cells = [4, 4, 20]", "cells = [4, -1, 20]"),
        &["`domain.cells[1]` = -1", "≥ 1"],
    );
    assert_err(
        &BASE.replace("cells = [4, 4, 20]", "cells = [4, 4, 2.5]"),
        &["`domain.cells[2]`", "invalid type"],
    );
    assert_err(
        &BASE.replace("cells = [4, 4, 20]", "cells = [100000, 100000, 100000]"),
        &["too many cells"],
    );
    assert_err(
        &BASE.replace("size = [0.02, 0.02, 0.1]", "size = [0.02, 0, 0.1]"),
        &["`domain.size[1]` = 0", "must be > 0"],
    );
    assert_err(
        &BASE.replace("size = [0.02, 0.02, 0.1]", "size = [0.02, 0.02, nan]"),
        &["`domain.size[2]`", "finite"],
    );
}

#[test]
fn boundaries_section() {
    let s = ok(&with(
        r#"
[fluid]
density = 998
viscosity = 1e-3
[boundaries]
x_low = { type = "periodic" }
x_high = { type = "periodic" }
y_low = { type = "wall" }
z_low = { type = "velocity_inlet", velocity = "5 cm/s" }
z_high = { type = "pressure_outlet", pressure = "1 kPa" }
"#,
    ));
    assert_eq!(s.boundaries[0], [Boundary::Periodic; 2]);
    assert_eq!(s.boundaries[1], [Boundary::Wall; 2]);
    assert_eq!(
        s.boundaries[2],
        [
            Boundary::VelocityInlet { velocity: 0.05 },
            Boundary::PressureOutlet { pressure: 1000.0 }
        ]
    );
    assert_err(
        &with("[boundaries]\ny_high = { type = \"periodic\" }\n"),
        &["`boundaries.y_high`", "both sides", "`y_low` is not"],
    );
    assert_err(
        &with("[boundaries]\nz_low = { type = \"velocity_inlet\", velocity = 0.1 }\n"),
        &["needs a [fluid]"],
    );
    assert_err(
        &with("[boundaries]\nz_high = { type = \"pressure_outlet\" }\n"),
        &["missing field `pressure`"],
    );
    assert_err(
        &with("[boundaries]\nz_high = { type = \"wall\", pressure = 0 }\n"),
        &["unknown field `pressure`"],
    );
    assert_err(
        &with("[boundaries]\nz_top = { type = \"wall\" }\n"),
        &["`boundaries.z_top`", "x_low"],
    );
    assert_err(
        &with("[boundaries]\nz_high = { type = \"open\" }\n"),
        &["`boundaries.z_high.type` = \"open\"", "`pressure_outlet`"],
    );
}

#[test]
fn fluid_section() {
    let s = ok(&with(
        "[fluid]\ndensity = \"1.2 kg/m3\"\nviscosity = \"66.7 mPa s\"\ninitial_velocity = [\"1 cm/s\", 0, 0]\nwall_slip = \"free_slip\"\n",
    ));
    let f = s.fluid.unwrap();
    assert_eq!(f.density, 1.2);
    approx::assert_relative_eq!(f.viscosity, 0.0667);
    assert_eq!(f.initial_velocity, [0.01, 0.0, 0.0]);
    assert_eq!(f.wall_slip, WallSlip::FreeSlip);
    let f = ok(&with("[fluid]\ndensity = 998\nviscosity = \"1 cP\"\n"))
        .fluid
        .unwrap();
    assert_eq!(
        (f.initial_velocity, f.wall_slip),
        ([0.0; 3], WallSlip::NoSlip)
    );
    assert_err(
        &with("[fluid]\ndensity = 998\nviscosity = -1\n"),
        &["`fluid.viscosity` = -1", "> 0"],
    );
    assert_err(
        &with("[fluid]\ndensity = 998\nviscosity = \"1 Pa\"\n"),
        &["`fluid.viscosity`", "wrong unit dimension", "pressure"],
    );
    assert_err(
        &with("[fluid]\ndensity = 998\n"),
        &["`fluid.viscosity`", "missing field"],
    );
    assert_err(
        &with("[fluid]\ndensity = 998\nviscosity = 1e-3\nwall_slip = \"partial\"\n"),
        &["`no_slip` or `free_slip`"],
    );
}

#[test]
fn species_section_and_distributions() {
    let s = ok(&with_particles(
        r#"
[[species]]
name = "sand"
density = "2.65 g/cm3"
size = { distribution = "uniform", min = "100 um", max = "300 um" }
[[species]]
name = "n"
density = 1000
size = { distribution = "normal", mean = "200 um", std_dev = "20 um", min = "100 um", max = "300 um", basis = "volume" }
[[species]]
name = "ln"
density = 1000
size = { distribution = "log_normal", median = "200 um", geometric_std = 1.5, min = "50 um", max = "1 mm" }
[[species]]
name = "sv"
density = 1000
size = { distribution = "sieve", points = [["100 um", 0], ["200 um", 0.5], ["400 um", 1]] }
"#,
    ));
    assert_eq!(s.species.len(), 5);
    assert_eq!(
        s.species[0].size,
        SizeDistribution::Fixed { diameter: 2e-4 }
    );
    assert_eq!(s.species[1].density, 2650.0);
    assert_eq!(
        s.species[1].size,
        SizeDistribution::Uniform {
            min: 1e-4,
            max: 3e-4,
            basis: Basis::Number
        }
    );
    assert!(matches!(
        s.species[2].size,
        SizeDistribution::Normal {
            basis: Basis::Volume,
            ..
        }
    ));
    assert!(matches!(
        s.species[3].size,
        SizeDistribution::LogNormal {
            geometric_std: 1.5,
            basis: Basis::Number,
            ..
        }
    ));
    assert_eq!(
        s.species[4].size,
        SizeDistribution::Sieve {
            points: vec![(1e-4, 0.0), (2e-4, 0.5), (4e-4, 1.0)],
            basis: Basis::Volume
        }
    );
    let sp = |size: &str| {
        with_particles(&format!(
            "[[species]]\nname = \"b\"\ndensity = 1000\nsize = {size}\n"
        ))
    };
    assert_err(
        &sp(r#"{ distribution = "fixed", diameter = 0 }"#),
        &["`species[1].size.diameter` = 0", "> 0"],
    );
    assert_err(
        &sp(r#"{ distribution = "cubic", diameter = 1 }"#),
        &["`fixed`, `uniform`, `normal`, `log_normal`, `sieve`"],
    );
    assert_err(
        &sp(r#"{ distribution = "uniform", min = 2e-4, max = 1e-4 }"#),
        &["`species[1].size.max`", "min < max"],
    );
    assert_err(
        &sp(r#"{ distribution = "normal", mean = 5e-4, std_dev = 1e-5, min = 1e-4, max = 3e-4 }"#),
        &["`species[1].size.mean`", "[min, max]"],
    );
    assert_err(
        &sp(
            r#"{ distribution = "log_normal", median = 2e-4, geometric_std = 1.0, min = 1e-4, max = 3e-4 }"#,
        ),
        &["`species[1].size.geometric_std`", "> 1"],
    );
    assert_err(
        &sp(r#"{ distribution = "sieve", points = [[1e-4, 0.1], [2e-4, 1]] }"#),
        &["points[0][1]", "first sieve fraction must be 0"],
    );
    assert_err(
        &sp(
            r#"{ distribution = "sieve", points = [[1e-4, 0], [2e-4, 0.6], [3e-4, 0.4], [4e-4, 1]] }"#,
        ),
        &["points[2][1]", "increasing"],
    );
    assert_err(
        &sp(r#"{ distribution = "sieve", points = [[1e-4, 0]] }"#),
        &["at least 2 points"],
    );
    assert_err(
        &sp(r#"{ distribution = "sieve", points = [[1e-4, 0], [2e-4, 1.5]] }"#),
        &["points[1][1]", "[0, 1]"],
    );
    assert_err(
        &sp(r#"{ distribution = "fixed", diameter = 1e-4, basis = "volume" }"#),
        &["unknown field `basis`"],
    );
    assert_err(&with_particles("[[species]]\nname = \"\"\ndensity = 1\nsize = { distribution = \"fixed\", diameter = 1 }\n"), &["`species[1].name`"]);
    assert_err(&format!("{BASE}\n[[species]]\nname = \"g\"\ndensity = 2500\nsize = {{ distribution = \"fixed\", diameter = 1e-4 }}\n"), &["missing [walls]"]);
}

#[test]
fn fill_section() {
    let fill = |body: &str| {
        with_particles(&format!("[[fill]]\nspecies = \"glass\"\nregion = {{ shape = \"box\", min = [0, 0, 0], max = [0.02, 0.02, 0.08] }}\n{body}\n"))
    };
    let s = ok(&fill(
        "volume_fraction = 0.1\nparcels_per_cell = 8\ntag = 3\nvelocity = [0, 0, \"-1 cm/s\"]",
    ));
    assert_eq!(
        s.fills[0],
        Fill {
            species: 0,
            region: Region::Box {
                min: [0.0; 3],
                max: [0.02, 0.02, 0.08]
            },
            volume_fraction: 0.1,
            velocity: [0.0, 0.0, -0.01],
            parcels: ParcelCount::PerCell(8.0),
            placement: Placement::Random,
            tag: 3
        }
    );
    let s = ok(&fill("volume_fraction = 0.7\nparticles_per_parcel = 50"));
    assert_eq!(s.fills[0].parcels, ParcelCount::ParticlesPerParcel(50.0));
    assert_eq!(
        s.fills[0].volume_fraction, 0.7,
        "fill above close pack is allowed"
    );
    assert_err(
        &fill("volume_fraction = 0\nparcels_per_cell = 8"),
        &["`fill[0].volume_fraction` = 0", "(0, 1)"],
    );
    assert_err(
        &fill("volume_fraction = 0.1\nparcels_per_cell = -8"),
        &["`fill[0].parcels_per_cell` = -8", "> 0"],
    );
    assert_err(
        &fill("volume_fraction = 0.1\nparcels_per_cell = 8\ntag = -1"),
        &["`fill[0].tag`"],
    );
    // Partly outside the domain is allowed (clipped by the solver); entirely outside is not.
    let part = fill("volume_fraction = 0.1\nparcels_per_cell = 8")
        .replace("max = [0.02, 0.02, 0.08]", "max = [0.05, 0.02, 0.08]");
    ok(&part);
    let bad = fill("volume_fraction = 0.1\nparcels_per_cell = 8")
        .replace("max = [0.02, 0.02, 0.08]", "max = [0.02, 0.0, 0.08]");
    assert_err(&bad, &["`fill[0].region.max[1]`", "greater than min"]);
    let bad = fill("volume_fraction = 0.1\nparcels_per_cell = 8")
        .replace("shape = \"box\"", "shape = \"sphere\"");
    assert_err(&bad, &["unknown variant `sphere`", "`box`"]);
}

#[test]
fn drag_section() {
    for (name, h) in [
        ("gidaspow_ettehadieh", Hindrance::GidaspowEttehadieh),
        ("richardson_zaki", Hindrance::RichardsonZaki),
        ("barnea_mizrahi", Hindrance::BarneaMizrahi),
        ("none", Hindrance::None),
    ] {
        assert_eq!(
            ok(&with(&format!("[drag]\nhindrance = \"{name}\"\n")))
                .drag
                .hindrance,
            h
        );
    }
    assert_eq!(
        ok(&with("[drag]\n")).drag.hindrance,
        Hindrance::GidaspowEttehadieh
    );
    assert_err(
        &with("[drag]\nhindrance = \"wen_yu\"\n"),
        &["`drag.hindrance`", "`richardson_zaki`"],
    );
}

#[test]
fn stress_section() {
    let full = "[stress]\nps = \"10 Pa\"\nbeta = 3\ntheta_cp = 0.6\nepsilon = 1e-7\n";
    let s = ok(&with(full)).stress.unwrap();
    assert_eq!(
        s,
        StressSpec {
            ps: 10.0,
            beta: 3.0,
            theta_cp: 0.6,
            epsilon: 1e-7,
            one_sided: true,
            realised_operator: false
        }
    );
    let opt = ok(&with(&format!(
        "{full}one_sided = false\nrealised_operator = true\n"
    )))
    .stress
    .unwrap();
    assert!(!opt.one_sided && opt.realised_operator);
    assert_err(
        &with(&format!("{full}realised_operator = \"yes\"\n")),
        &["realised_operator"],
    );
    for key in ["ps", "beta", "theta_cp", "epsilon"] {
        let text: String = full
            .lines()
            .filter(|l| !l.starts_with(&format!("{key} =")))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_err(
            &with(&text),
            &[
                &format!("`stress.{key}`"),
                &format!("missing field `{key}`"),
            ],
        );
    }
    assert_err(
        &with(&full.replace("0.6", "1.5")),
        &["`stress.theta_cp` = 1.5"],
    );
    assert_err(
        &with(&format!("{full}restitution = 0.5\n")),
        &["`stress.restitution`", "unknown"],
    );
    assert_err(
        &with(&full.replace("\"10 Pa\"", "\"10 s\"")),
        &["`stress.ps`", "wrong unit dimension"],
    );
    assert_err(
        &with(&full.replace("beta = 3", "beta = 0")),
        &["`stress.beta` = 0"],
    );
}

#[test]
fn collision_damping_section() {
    let stress = "[stress]\nps = 10\nbeta = 3\ntheta_cp = 0.6\nepsilon = 1e-7\n";
    let d = "[collision_damping]\nrestitution = 0.9\n";
    let s = ok(&with(&format!("{stress}{d}")));
    assert_eq!(s.damping, Some(DampingSpec { restitution: 0.9 }));
    assert_eq!(ok(&with(stress)).damping, None);
    assert_err(
        &with(&format!("{stress}[collision_damping]\n")),
        &[
            "`collision_damping.restitution`",
            "missing field `restitution`",
        ],
    );
    for bad in ["1.0", "1.5", "-0.1"] {
        assert_err(
            &with(&format!("{stress}{}", d.replace("0.9", bad))),
            &["`collision_damping.restitution`", "below 1"],
        );
    }
    assert_err(
        &with(d),
        &["`collision_damping`", "needs a [stress] section"],
    );
}

#[test]
fn walls_and_solids_sections() {
    let s = ok(&with_particles(
        "[[solid]]\nshape = \"box\"\nmin = [0, 0, 0.04]\nmax = [\"1 cm\", 0.02, 0.05]\n",
    ));
    assert_eq!(
        s.walls,
        WallSpec {
            normal_restitution: 0.3,
            tangential_restitution: 0.9
        }
    );
    assert_eq!(
        s.solids,
        vec![SolidBody {
            name: "solid0".into(),
            shape: Shape::Box {
                min: [0.0, 0.0, 0.04],
                max: [0.01, 0.02, 0.05]
            },
            remove_at: None,
        }]
    );
    assert_err(
        &with_particles("[[solid]]\nshape = \"box\"\nmin = [1, 1, 1]\nmax = [2, 2, 2]\n"),
        &["`solid[0]`", "does not intersect"],
    );
    assert_err(
        &with_particles("").replace(
            "tangential_restitution = 0.9",
            "tangential_restitution = -0.1",
        ),
        &["`walls.tangential_restitution` = -0.1"],
    );
}

#[test]
fn time_section() {
    let t = ok(&BASE.replace(
        "end = 20\nmax_dt = 1e-3",
        "end = \"2 min\"\nmax_dt = \"5 ms\"\ncfl_fluid = 0.4\ncfl_parcel = 0.2\npressure_tolerance = 1e-8\npressure_max_iterations = 500",
    ))
    .time;
    assert_eq!(
        t,
        TimeSpec {
            end: 120.0,
            max_dt: 5e-3,
            cfl_fluid: 0.4,
            cfl_parcel: 0.2,
            pressure_tolerance: 1e-8,
            pressure_max_iterations: 500
        }
    );
    assert_err(
        &BASE.replace("end = 20", "end = -1"),
        &["`time.end` = -1", "> 0"],
    );
    assert_err(
        &BASE.replace("max_dt = 1e-3", "max_dt = \"1 m\""),
        &["`time.max_dt`", "wrong unit dimension"],
    );
    assert_err(&with("cfl_fluid = 2\n"), &["`time.cfl_fluid` = 2"]);
    assert_err(
        &with("pressure_max_iterations = 0\n"),
        &["`time.pressure_max_iterations` = 0"],
    );
}

#[test]
fn output_section() {
    let o = ok(&with(
        "[output]\ninterval = \"2 s\"\nmonitor_interval = \"10 ms\"\ncheckpoint_interval = \"0.5 min\"\nvtu = false\nhdf5 = true\n",
    ))
    .output;
    assert_eq!(
        o,
        OutputSpec {
            interval: Some(2.0),
            monitor_interval: Some(0.01),
            checkpoint_interval: Some(30.0),
            vtu: false,
            hdf5: true
        }
    );
    assert_err(
        &with("[output]\ninterval = 0\n"),
        &["`output.interval` = 0"],
    );
    assert_err(
        &with("[output]\nvtu = \"yes\"\n"),
        &["`output.vtu`", "invalid type"],
    );
    assert_err(
        &with("[output]\ncheckpoint_interval = \"-1 s\"\n"),
        &["`output.checkpoint_interval`", "must be > 0"],
    );
    assert_err(
        &with("[output]\ncheckpoint_interval = \"1 m\"\n"),
        &["`output.checkpoint_interval`"],
    );
}

#[test]
fn kinetic_energy_and_solids_extent_monitors() {
    let s = ok(&with_particles(
        r#"
[[monitor]]
name = "ke"
type = "kinetic_energy"
min = [0, 0, 0]
max = [0.02, 0.02, 0.05]
[[monitor]]
name = "front"
type = "solids_extent"
min = [0, 0, 0.01]
max = [0.02, 0.02, 0.05]
axis = "z"
fraction = 0.02
species = "glass"
"#,
    ));
    let k: Vec<_> = s.monitors.iter().map(|m| m.kind.clone()).collect();
    assert_eq!(
        k,
        vec![
            MonitorKind::KineticEnergy {
                min: [0.0; 3],
                max: [0.02, 0.02, 0.05],
                species: None
            },
            MonitorKind::SolidsExtent {
                min: [0.0, 0.0, 0.01],
                max: [0.02, 0.02, 0.05],
                axis: 2,
                fraction: 0.02,
                species: Some(0)
            },
        ]
    );
    let m = |body: &str| with_particles(&format!("[[monitor]]\n{body}\n"));
    assert_err(
        &m("name = \"f\"\ntype = \"solids_extent\"\nmin = [0, 0, 0]\nmax = [0.02, 0.02, 0.05]\naxis = \"z\"\nfraction = 0.5"),
        &["`monitor[0].fraction` = 0.5", "[0, 0.5)"],
    );
    assert_err(
        &m("name = \"f\"\ntype = \"kinetic_energy\"\nmin = [0, 0, 0.05]\nmax = [0.02, 0.02, 0.01]"),
        &["`monitor[0].max", "greater than min"],
    );
}

#[test]
fn monitor_section() {
    let s = ok(&with_particles(
        r#"
[fluid]
density = 998
viscosity = 1e-3
[[monitor]]
name = "mass_low"
type = "solids_mass"
min = [0, 0, 0]
max = [0.02, 0.02, 0.05]
species = "glass"
[[monitor]]
name = "flux_mid"
type = "solids_flux"
axis = "z"
position = "5 cm"
[[monitor]]
name = "p_bottom"
type = "pressure"
point = [0.01, 0.01, 0]
[[monitor]]
name = "theta_axis"
type = "volume_fraction_line"
start = [0.01, 0.01, 0]
end = [0.01, 0.01, 0.1]
points = 40
"#,
    ));
    let k: Vec<_> = s
        .monitors
        .iter()
        .map(|m| (m.name.as_str(), m.kind.clone()))
        .collect();
    assert_eq!(
        k,
        vec![
            (
                "mass_low",
                MonitorKind::SolidsMass {
                    min: [0.0; 3],
                    max: [0.02, 0.02, 0.05],
                    species: Some(0)
                }
            ),
            (
                "flux_mid",
                MonitorKind::SolidsFlux {
                    axis: 2,
                    position: 0.05,
                    species: None
                }
            ),
            (
                "p_bottom",
                MonitorKind::Pressure {
                    point: [0.01, 0.01, 0.0]
                }
            ),
            (
                "theta_axis",
                MonitorKind::VolumeFractionLine {
                    start: [0.01, 0.01, 0.0],
                    end: [0.01, 0.01, 0.1],
                    points: 40,
                    species: None
                }
            ),
        ]
    );
    let m = |body: &str| {
        with_particles(&format!(
            "[fluid]\ndensity = 998\nviscosity = 1e-3\n[[monitor]]\n{body}\n"
        ))
    };
    assert_err(
        &m("name = \"f\"\ntype = \"solids_flux\"\naxis = \"w\"\nposition = 0"),
        &["`x`, `y`, `z`"],
    );
    assert_err(
        &m("name = \"f\"\ntype = \"solids_flux\"\naxis = \"x\"\nposition = 0.5"),
        &["`monitor[0].position` = 0.5", "within the domain"],
    );
    assert_err(&m("name = \"f\"\ntype = \"solids_mass\"\nmin = [0, 0, 0]\nmax = [0.02, 0.02, 0.05]\nspecies = \"sand\""), &["`monitor[0].species`", "unknown species `sand`"]);
    assert_err(
        &m("name = \"f\"\ntype = \"solids_mass\"\nmin = [0, 0, 0]\nmax = [0.03, 0.02, 0.05]"),
        &["`monitor[0].max`", "outside"],
    );
    assert_err(&m("name = \"l\"\ntype = \"volume_fraction_line\"\nstart = [0, 0, 0]\nend = [0, 0, 0.1]\npoints = 1"), &["`monitor[0].points` = 1"]);
    assert_err(
        &m("name = \"p\"\ntype = \"pressure\"\npoint = [0, 0, 0]\nspecies = \"glass\""),
        &["unknown field `species`"],
    );
    assert_err(
        &m("name = \"p q\"\ntype = \"pressure\"\npoint = [0, 0, 0]"),
        &["`monitor[0].name`", "CSV"],
    );
    assert_err(
        &with("[[monitor]]\nname = \"p\"\ntype = \"pressure\"\npoint = [0, 0, 0]\n"),
        &["needs a [fluid]"],
    );
}

#[test]
fn errors_carry_line_column_key_and_value() {
    let text = with_particles("").replace("density = 2500", "density = \"2500 kg/m2\"");
    let e = parse_case(&text, "dir/x.toml").unwrap_err();
    assert_eq!(e.kind, CaseErrorKind::Invalid);
    assert_eq!(e.key.as_deref(), Some("species[0].density"));
    assert_eq!(e.value.as_deref(), Some("\"2500 kg/m2\""));
    let line = text.lines().position(|l| l.contains("kg/m2")).unwrap() + 1;
    assert_eq!((e.line, e.column), (Some(line), Some(11)));
    let m = e.to_string();
    assert!(
        m.starts_with(&format!(
            "dir/x.toml:{line}:11: `species[0].density` = \"2500 kg/m2\": unknown unit"
        )),
        "{m}"
    );
    assert!(m.contains("kg/m3, g/cm3"), "{m}");
}

#[test]
fn never_panics_on_odd_input() {
    let odd = [
        "",
        "\u{0}",
        "version = 1",
        "version = 1\n[domain]\nsize = 1",
        "version = 1\ndomain = 3",
        "version = 1\n[[domain]]\n",
        "version = 1\ngravity = [\"\", \"µ\", \"9.81 µµ\"]\n",
        "version = 99999999999999999999",
        "[version]\n",
        "version = 1\n[time]\nend = \"1e400 s\"\n",
        "version = 1\n\u{feff}x = 1",
        "version = 1\n[[species]]\nname = \"é\"\n",
        "version = 1\n[fluid]\ndensity = inf\nviscosity = nan\n",
    ];
    for t in odd {
        assert!(parse_case(t, "odd.toml").is_err(), "{t:?}");
    }
    // Every prefix of a valid case: error or scene, never a panic.
    let full = include_str!("../../cases/settling_mono.toml");
    for (i, _) in full.char_indices().step_by(7) {
        let _ = parse_case(&full[..i], "prefix.toml");
    }
}

#[test]
fn type_errors_inside_tagged_tables_name_the_key() {
    let text = with_particles(
        "[[monitor]]\nname = \"l\"\ntype = \"volume_fraction_line\"\nstart = [0, 0, 0]\nend = [0, 0, 0.1]\npoints = \"forty\"\n",
    );
    assert_err(&text, &["`monitor[0].points` = \"forty\"", "invalid type"]);
    let text = with("[boundaries]\nz_high = { type = \"pressure_outlet\", pressure = true }\n");
    assert_err(
        &text,
        &[
            "`boundaries.z_high.pressure` = true",
            "invalid type: boolean",
        ],
    );
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    const FULL: &str = include_str!("../../cases/settling_mono.toml");

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_text_never_panics(t in "\\PC{0,200}") {
            let _ = parse_case(&t, "fuzz.toml");
        }

        #[test]
        fn mutated_case_never_panics(pos in 0usize..FULL.len(), len in 0usize..12, rep in "[ -~µ]{0,6}") {
            let mut s = FULL.to_string();
            let mut a = pos.min(s.len());
            while !s.is_char_boundary(a) { a -= 1; }
            let mut b = (a + len).min(s.len());
            while !s.is_char_boundary(b) { b -= 1; }
            s.replace_range(a..b, &rep);
            if let Err(e) = parse_case(&s, "fuzz.toml") {
                let m = e.to_string();
                prop_assert!(m.starts_with("fuzz.toml"), "{}", m);
            }
        }
    }
}

#[test]
fn fill_placement_lattice_and_unknown_value() {
    let fill = |body: &str| {
        with_particles(&format!("[[fill]]\nspecies = \"glass\"\nregion = {{ shape = \"box\", min = [0, 0, 0], max = [0.02, 0.02, 0.08] }}\n{body}\n"))
    };
    let s = ok(&fill(
        "volume_fraction = 0.1\nparcels_per_cell = 8\nplacement = \"lattice\"",
    ));
    assert_eq!(s.fills[0].placement, Placement::Lattice);
    let e = parse_case(
        &fill("volume_fraction = 0.1\nparcels_per_cell = 8\nplacement = \"grid\""),
        "t.toml",
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("random") && msg.contains("lattice"), "{msg}");
}

/// BASE with a 10 cm cube domain and the given solid tables.
fn with_solids(solids: &str) -> String {
    format!(
        "{}{solids}",
        BASE.replace("size = [0.02, 0.02, 0.1]", "size = [0.1, 0.1, 0.1]")
    )
}

const HOPPER: &str = r#"
[[solid]]
name = "hopper"
shape = "difference"
base = { shape = "box", min = [0, 0, 0], max = ["10 cm", "10 cm", "10 cm"] }
minus = [
  { shape = "cylinder", start = ["5 cm", "5 cm", "6 cm"], end = ["5 cm", "5 cm", "11 cm"], radius = "4 cm" },
  { shape = "frustum", start = ["5 cm", "5 cm", "3 cm"], end = ["5 cm", "5 cm", "6 cm"], radius_start = "5 mm", radius_end = "4 cm" },
]

[[solid]]
name = "gate"
shape = "box"
min = ["4 cm", "4 cm", "2.5 cm"]
max = ["6 cm", "6 cm", "3 cm"]
remove_at = "0.5 s"
"#;

#[test]
fn solids_of_every_shape_and_csg() {
    let s = ok(&with_solids(HOPPER));
    assert_eq!(s.solids.len(), 2);
    assert_eq!(s.solids[0].name, "hopper");
    assert_eq!(s.solids[0].remove_at, None);
    assert_eq!(s.solids[1].remove_at, Some(0.5));
    match &s.solids[0].shape {
        Shape::Difference { base, minus } => {
            assert!(matches!(**base, Shape::Box { .. }));
            assert_eq!(
                minus[1],
                Shape::Frustum {
                    start: [0.05, 0.05, 0.03],
                    end: [0.05, 0.05, 0.06],
                    radius_start: 0.005,
                    radius_end: 0.04
                }
            );
        }
        other => panic!("{other:?}"),
    }
    // Sub-tables work as well as inline tables; default names.
    let s = ok(&with_solids(
        r#"
[[solid]]
shape = "union"
[[solid.shapes]]
shape = "sphere"
center = ["5 cm", "5 cm", "5 cm"]
radius = "1 cm"
[[solid.shapes]]
shape = "half_space"
point = [0, 0, "1 cm"]
normal = [0, 0, 2]

[[solid]]
shape = "complement"
of = { shape = "intersection", shapes = [{ shape = "box", min = [0, 0, 0], max = [1, 1, 1] }] }
"#,
    ));
    assert_eq!(s.solids[0].name, "solid0");
    assert_eq!(s.solids[1].name, "solid1");
    match &s.solids[0].shape {
        Shape::Union(v) => assert_eq!(
            v[1],
            Shape::HalfSpace {
                point: [0.0, 0.0, 0.01],
                normal: [0.0, 0.0, 1.0]
            }
        ),
        other => panic!("{other:?}"),
    }
}

#[test]
fn transforms_rotate_then_translate() {
    let s = ok(&with_solids(
        r#"
[[solid]]
shape = "box"
min = [-0.02, -0.01, -0.01]
max = [0.02, 0.01, 0.01]
rotate = { axis = [0, 0, 1], angle = "90 deg" }
translate = ["5 cm", "5 cm", "5 cm"]
"#,
    ));
    let Shape::Transformed { transform, .. } = &s.solids[0].shape else {
        panic!("{:?}", s.solids[0].shape)
    };
    // (0.02, 0, 0) → rotated to (0, 0.02, 0) → moved to (0.05, 0.07, 0.05).
    let p = transform.apply([0.02, 0.0, 0.0]);
    for (a, b) in p.iter().zip([0.05, 0.07, 0.05]) {
        assert!((a - b).abs() < 1e-15, "{p:?}");
    }
    // Rotation about a point.
    let s = ok(&with_solids(
        r#"
[[solid]]
shape = "cylinder"
start = [0.05, 0.05, 0.0]
end = [0.05, 0.05, 0.1]
radius = 0.01
rotate = { axis = [1, 0, 0], angle = 1.5707963267948966, about = [0.05, 0.05, 0.05] }
"#,
    ));
    let Shape::Transformed { transform, .. } = &s.solids[0].shape else {
        panic!()
    };
    let p = transform.apply([0.05, 0.05, 0.0]);
    for (a, b) in p.iter().zip([0.05, 0.1, 0.05]) {
        assert!((a - b).abs() < 1e-15, "{p:?}");
    }
}

#[test]
fn solid_errors() {
    let cyl = |extra: &str| {
        with_solids(&format!(
            "[[solid]]\nshape = \"cylinder\"\nstart = [0, 0, 0]\nend = [0, 0, 0.1]\nradius = 0.01\n{extra}"
        ))
    };
    assert_err(
        &cyl("").replace("radius = 0.01", "radius = \"-1 cm\""),
        &["`solid[0].radius` = \"-1 cm\"", "must be > 0"],
    );
    assert_err(
        &cyl("").replace("end = [0, 0, 0.1]", "end = [0, 0, 0]"),
        &["`solid[0].end`", "zero axis"],
    );
    assert_err(
        &cyl("remove_at = \"-1 s\""),
        &["`solid[0].remove_at`", "> 0"],
    );
    assert_err(&cyl("remove_at = \"1 m\""), &["wrong unit dimension"]);
    assert_err(
        &cyl("rotate = { axis = [0, 0, 0], angle = \"1 deg\" }"),
        &["`solid[0].rotate.axis`", "non-zero"],
    );
    assert_err(
        &cyl("rotate = { axis = [0, 0, 1], angle = \"1 cm\" }"),
        &["`solid[0].rotate.angle`", "an angle"],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"frustum\"\nstart = [0, 0, 0]\nend = [0, 0, 1]\nradius_start = 0\nradius_end = 0\n"),
        &["`solid[0].radius_end`", "cannot both be 0"],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"half_space\"\npoint = [0, 0, 0]\nnormal = [0, 0, 0]\n"),
        &["`solid[0].normal`", "non-zero"],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"union\"\nshapes = []\n"),
        &["`solid[0].shapes`", "at least one"],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"difference\"\nbase = { shape = \"box\", min = [0, 0, 0], max = [1, 1, 1], remove_at = 1 }\nminus = [{ shape = \"sphere\", center = [0, 0, 0], radius = 1 }]\n"),
        &["`solid[0].base.remove_at`", "belongs to the [[solid]] table"],
    );
    assert_err(
        &format!(
            "{}{}",
            with_solids(HOPPER),
            "[[solid]]\nname = \"gate\"\nshape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n"
        ),
        &["`solid[2].name`", "already used by solid[1]"],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"sphere\"\ncenter = [1, 1, 1]\nradius = 0.1\n"),
        &["`solid[0]`", "does not intersect"],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"cone\"\n"),
        &[
            "`solid[0].shape` = \"cone\"",
            "unknown variant `cone`",
            "`frustum`",
        ],
    );
    assert_err(
        &with_solids("[[solid]]\nshape = \"stl\"\nfile = \"x.stl\"\nunit = \"furlong\"\n"),
        &["`solid[0].unit`", "unknown unit"],
    );
}

/// ASCII STL of the box [lo, hi], outward.
fn box_stl(lo: [f64; 3], hi: [f64; 3], drop_last: bool) -> String {
    let v = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut s = String::from("solid box\n");
    let mut tris = Vec::new();
    for q in quads {
        tris.push([q[0], q[1], q[2]]);
        tris.push([q[0], q[2], q[3]]);
    }
    if drop_last {
        tris.pop();
    }
    for t in tris {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for i in t {
            let p = v(i);
            s.push_str(&format!("vertex {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str("endloop\nendfacet\n");
    }
    s.push_str("endsolid box\n");
    s
}

#[test]
fn stl_solids_are_read_relative_to_the_case_file() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("meshes");
    std::fs::create_dir(&sub).unwrap();
    std::fs::write(
        sub.join("block.stl"),
        box_stl([10.0, 10.0, 0.0], [90.0, 90.0, 20.0], false),
    )
    .unwrap();
    std::fs::write(
        sub.join("open.stl"),
        box_stl([10.0, 10.0, 0.0], [90.0, 90.0, 20.0], true),
    )
    .unwrap();
    std::fs::write(sub.join("junk.stl"), "hello").unwrap();
    let case = dir.path().join("case.toml");
    let write = |extra: &str| {
        std::fs::write(&case, with_solids(extra)).unwrap();
        crate::case::load_case(&case)
    };
    let (s, _) = write("[[solid]]\nshape = \"stl\"\nfile = \"meshes/block.stl\"\nunit = \"mm\"\n")
        .unwrap_or_else(|e| panic!("{e}"));
    let Shape::Mesh(m) = &s.solids[0].shape else {
        panic!()
    };
    assert_eq!((m.vertices.len(), m.triangles.len()), (8, 12));
    assert!(m.vertices.contains(&[0.09, 0.09, 0.02]));
    let msg = |extra: &str| write(extra).unwrap_err().to_string();
    let m = msg("[[solid]]\nshape = \"stl\"\nfile = \"meshes/none.stl\"\n");
    assert!(
        m.contains("`solid[0].file`")
            && m.contains("cannot read STL file")
            && m.contains("meshes/none.stl"),
        "{m}"
    );
    let m = msg("[[solid]]\nshape = \"stl\"\nfile = \"meshes/open.stl\"\n");
    assert!(
        m.contains("not watertight") && m.contains("3 edge(s)"),
        "{m}"
    );
    let m = msg("[[solid]]\nshape = \"stl\"\nfile = \"meshes/junk.stl\"\n");
    assert!(m.contains("not an STL file"), "{m}");
}

#[test]
fn locate_points_at_a_key_found_after_reading() {
    let text = "version = 1\n[[solid]]\nshape = \"box\"\n[[fill]]\nspecies = \"s\"\nregion = { shape = \"box\" }\n";
    let e = super::locate(text, "c.toml", "fill[0].region", "inside the solids");
    assert_eq!(
        (e.line, e.key.as_deref()),
        (Some(6), Some("fill[0].region"))
    );
    assert!(
        e.to_string()
            .starts_with("c.toml:6:10: `fill[0].region` = { shape = \"box\" }: inside the solids"),
        "{e}"
    );
    let e = super::locate(text, "c.toml", "solid", "fill the domain");
    assert_eq!(e.key.as_deref(), Some("solid"));
    assert!(e.line.is_some(), "{e}");
}
