//! Property tests of the experiment parser: whatever bytes or TOML values a user writes, the
//! parser returns a value or an error — never a panic — and an error speaks the file's
//! language (no type names of the program, no endless quoted line).

use proptest::prelude::*;
use sandpack_config::from_toml;

const TINY: &str = include_str!("../../../examples/quick.toml");

/// Keys of the tiny experiment whose values the properties replace.
const KEYS: &[&str] = &[
    "porosity",
    "seed",
    "kn",
    "ks",
    "density",
    "friction",
    "wall_friction",
    "local_damping",
    "confining",
    "increment",
    "increment_steps",
    "tolerance",
    "unbalanced_force",
    "rate",
    "axial_strain",
    "history_interval",
    "snapshot_strains",
    "enabled",
    "geometry",
    "distribution",
    "contact",
    "procedure",
];

/// A TOML value of any shape, written as TOML text.
fn toml_value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| {
            if v.is_nan() {
                "nan".to_string()
            } else if v.is_infinite() {
                if v > 0.0 { "inf".into() } else { "-inf".into() }
            } else {
                format!("{v:e}")
            }
        }),
        any::<bool>().prop_map(|v| v.to_string()),
        "[ -~]{0,40}".prop_map(|s| format!("{:?}", s)),
        prop_oneof![
            Just("\"40 %\""),
            Just("\"1e-300 N/m\""),
            Just("\"50 psi\""),
            Just("\"-3 mm\""),
            Just("\"10 m\""),
            Just("\"0 /s\""),
            Just("\"1 mPa s\""),
            Just("\"medium-ottawa\""),
            Just("\"hertz-mindlin\""),
        ]
        .prop_map(str::to_string),
    ];
    leaf.prop_recursive(3, 16, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(("[a-z_]{1,10}", inner), 0..4).prop_map(|v| {
                let body: Vec<String> = v.into_iter().map(|(k, x)| format!("{k} = {x}")).collect();
                format!("{{ {} }}", body.join(", "))
            }),
        ]
    })
}

fn assert_plain(e: &str) {
    for word in [
        "struct ", "enum ", "Section", "untagged", " f64", " u64", " u32",
    ] {
        assert!(!e.contains(word), "error shows '{word}': {e}");
    }
    assert!(e.len() < 4000, "error of {} bytes", e.len());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = from_toml(&text) {
            assert_plain(&e.to_string());
        }
    }

    #[test]
    fn arbitrary_values_for_known_keys(key in prop::sample::select(KEYS), value in toml_value()) {
        // Replace the first line that sets `key` (an inline table line for geometry).
        let mut done = false;
        let text: String = TINY
            .lines()
            .map(|l| {
                if !done && l.split('=').next().is_some_and(|k| k.trim() == key) {
                    done = true;
                    format!("{key} = {value}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        if let Err(e) = from_toml(&text) {
            assert_plain(&e.to_string());
        }
    }

    #[test]
    fn long_lines_are_not_echoed(n in 300usize..20_000) {
        let text = format!("name = \"{}\" = 1\n{TINY}", "a".repeat(n));
        let e = from_toml(&text).unwrap_err().to_string();
        assert!(e.len() < 1000, "{} bytes", e.len());
    }
}
