//! Embree's device configuration string (`rtcNewDevice`'s argument: `isa=avx2,threads=2,…`),
//! checked before Embree sees it, and the kernel family Embree runs under it.
//!
//! Embree chooses its SIMD kernels by CPU at run time (SSE2, SSE4.2, AVX, AVX2, AVX-512), and
//! their arithmetic differs in the last bits, so the configuration is something users and CI
//! need to set and see. Embree itself accepts an unknown `isa=` name silently and runs its
//! SSE2 kernels instead (3.13.5 and 4.4.0 both, measured), so raytree refuses such names.

use super::EmbreeError;

/// The environment variable the command line reads when `--embree-config` is not given; the
/// test suite reads it too, so CI can run every Embree-facing test under each kernel.
pub const ENV_VAR: &str = "RAYTREE_EMBREE_CONFIG";

/// The `isa=` names Embree 3.13 and 4.x understand (`string_to_cpufeatures` in both; matched
/// case-insensitively, as Embree lower-cases them).
const ISA_NAMES: &[&str] = &[
    "sse", "sse2", "sse3", "ssse3", "sse41", "sse4.1", "sse42", "sse4.2", "avx", "avxi", "avx2",
    "avx512",
];

/// The settings whose value is an ISA name.
const ISA_KEYS: &[&str] = &["isa", "max_isa", "max_builder_isa"];

/// A kernel family: one of the instruction sets Embree's x86 packages compile kernels for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Isa {
    /// SSE2 (also what SSE, SSE3, SSSE3 and SSE4.1 select: no kernels of their own).
    Sse2,
    /// SSE4.2.
    #[serde(rename = "sse4.2")]
    Sse42,
    /// AVX (also AVXI).
    Avx,
    /// AVX2 with FMA.
    Avx2,
    /// AVX-512 (Skylake-X's F, CD, DQ, BW and VL).
    Avx512,
}

impl Isa {
    /// Every family, narrowest first.
    pub const ALL: [Isa; 5] = [Isa::Sse2, Isa::Sse42, Isa::Avx, Isa::Avx2, Isa::Avx512];

    /// The name `isa=` takes for it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Sse2 => "sse2",
            Isa::Sse42 => "sse4.2",
            Isa::Avx => "avx",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The kernels an `isa=` name selects (a known name, any case).
    fn of_name(name: &str) -> Option<Isa> {
        Some(match name.to_ascii_lowercase().as_str() {
            "sse" | "sse2" | "sse3" | "ssse3" | "sse41" | "sse4.1" => Isa::Sse2,
            "sse42" | "sse4.2" => Isa::Sse42,
            "avx" | "avxi" => Isa::Avx,
            "avx2" => Isa::Avx2,
            "avx512" => Isa::Avx512,
            _ => return None,
        })
    }

    /// Packet width Embree traces natively with these kernels (4 for SSE, 8 for AVX and AVX2,
    /// 16 for AVX-512).
    pub fn native_width(self) -> u32 {
        match self {
            Isa::Sse2 | Isa::Sse42 => 4,
            Isa::Avx | Isa::Avx2 => 8,
            Isa::Avx512 => 16,
        }
    }

    /// The widest family this CPU runs, by the same features Embree checks.
    pub fn of_cpu() -> Isa {
        cpu_isa()
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The feature sets of Embree's `sysinfo.h`, each including the one before: SSE4.2 = SSE2 +
/// SSE3 + SSSE3 + SSE4.1 + SSE4.2 + POPCNT; AVX adds AVX; AVX2 adds Embree's AVXI (F16C, and
/// in Embree 3 RDRAND) and AVX2, FMA, BMI1, BMI2, LZCNT; AVX-512 adds F, DQ, CD, BW, VL.
/// (`is_x86_feature_detected!` also checks that the OS saves the YMM/ZMM registers, as Embree
/// does.)
#[cfg(target_arch = "x86_64")]
fn cpu_isa() -> Isa {
    use std::arch::is_x86_feature_detected as has;
    let sse42 = has!("sse3") && has!("ssse3") && has!("sse4.1") && has!("sse4.2") && has!("popcnt");
    let avx = sse42 && has!("avx");
    let avxi = avx && has!("f16c") && (cfg!(embree_api = "4") || has!("rdrand"));
    let avx2 = avxi && has!("avx2") && has!("fma") && has!("bmi1") && has!("bmi2") && has!("lzcnt");
    let avx512 = avx2
        && has!("avx512f")
        && has!("avx512dq")
        && has!("avx512cd")
        && has!("avx512bw")
        && has!("avx512vl");
    match (avx512, avx2, avx, sse42) {
        (true, ..) => Isa::Avx512,
        (_, true, ..) => Isa::Avx2,
        (_, _, true, _) => Isa::Avx,
        (.., true) => Isa::Sse42,
        _ => Isa::Sse2,
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn cpu_isa() -> Isa {
    Isa::Sse2
}

/// A device configuration that raytree has checked: every ISA name in it is one Embree knows.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EmbreeConfig {
    text: String,
    /// The `isa=` (true) and `max_isa=` (false) settings, in order: Embree applies them in
    /// order, `isa=` replacing the enabled features and `max_isa=` capping them.
    isa_settings: Vec<(bool, Isa)>,
}

impl EmbreeConfig {
    /// Checks `text`: settings `key=value` separated by commas or spaces, as Embree parses
    /// them. An ISA setting naming an instruction set Embree does not know is an error (Embree
    /// would silently run its SSE2 kernels), as is an ISA key in the wrong case (Embree matches
    /// keys exactly and would ignore it); everything else is left for Embree to judge.
    pub fn parse(text: &str) -> Result<EmbreeConfig, EmbreeError> {
        let tokens = tokens(text);
        let mut config = EmbreeConfig {
            text: text.trim().to_string(),
            ..EmbreeConfig::default()
        };
        let refuse = |config: &EmbreeConfig, message: String| EmbreeError::Config {
            config: config.text.clone(),
            message,
        };
        let mut i = 0;
        while i < tokens.len() {
            let key = tokens[i];
            let assigns = tokens.get(i + 1) == Some(&"=");
            let lower = key.to_ascii_lowercase();
            if assigns && key != lower && ISA_KEYS.contains(&lower.as_str()) {
                return Err(refuse(
                    &config,
                    format!("'{key}' is not a setting Embree knows (its keys are lower-case: '{lower}')"),
                ));
            }
            if !(assigns && ISA_KEYS.contains(&key)) {
                i += 1;
                continue;
            }
            let value = tokens.get(i + 2).copied().unwrap_or("");
            let Some(isa) = Isa::of_name(value) else {
                return Err(refuse(
                    &config,
                    format!(
                        "'{key}={value}' names no instruction set Embree knows (Embree would \
                         silently run its SSE2 kernels); use one of {}",
                        ISA_NAMES.join(", ")
                    ),
                ));
            };
            match key {
                "isa" => config.isa_settings.push((true, isa)),
                "max_isa" => config.isa_settings.push((false, isa)),
                _ => {} // max_builder_isa: the builders only
            }
            i += 3;
        }
        Ok(config)
    }

    /// The configuration in [`ENV_VAR`], or the defaults when it is unset or empty.
    pub fn from_env() -> Result<EmbreeConfig, EmbreeError> {
        match std::env::var(ENV_VAR) {
            Ok(text) if !text.trim().is_empty() => EmbreeConfig::parse(&text),
            Ok(_) | Err(std::env::VarError::NotPresent) => Ok(EmbreeConfig::default()),
            Err(std::env::VarError::NotUnicode(raw)) => Err(EmbreeError::Config {
                config: raw.to_string_lossy().into_owned(),
                message: format!("{ENV_VAR} is not valid UTF-8"),
            }),
        }
    }

    /// The string handed to `rtcNewDevice` (empty: Embree's defaults).
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The kernels the last `isa=` forces, if one does.
    pub fn forced_isa(&self) -> Option<Isa> {
        self.isa_settings
            .iter()
            .rev()
            .find_map(|&(forces, isa)| forces.then_some(isa))
    }

    /// The kernel family Embree should run under this configuration on this CPU, before
    /// Embree's own packet widths are consulted: the CPU's widest, replaced by each `isa=` and
    /// capped by each `max_isa=` in order, as Embree applies them. `None` when the result asks
    /// for more than the CPU has (Embree refuses that).
    pub fn expected_isa(&self) -> Option<Isa> {
        let cpu = Isa::of_cpu();
        let chosen = self.isa_settings.iter().fold(
            cpu,
            |now, &(forces, isa)| if forces { isa } else { now.min(isa) },
        );
        (chosen <= cpu).then_some(chosen)
    }
}

/// Embree's tokens (its `TokenStream` as `State::parseString` sets it up): identifiers of
/// letters, digits, `_` and `.`; the symbols `=`, `,` and `|`; anything else separates.
fn tokens(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in text.char_indices() {
        let ident = c.is_ascii_alphanumeric() || c == '_' || c == '.';
        if ident {
            start.get_or_insert(i);
            continue;
        }
        if let Some(s) = start.take() {
            out.push(&text[s..i]);
        }
        if matches!(c, '=' | ',' | '|') {
            out.push(&text[i..i + 1]);
        }
    }
    if let Some(s) = start {
        out.push(&text[s..]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isa_names_are_checked_and_others_left_to_embree() {
        // Values are matched in any case, as Embree lower-cases them.
        let c = EmbreeConfig::parse("isa=AVX2, threads=2 verbose = 1").unwrap();
        assert_eq!(c.forced_isa(), Some(Isa::Avx2));
        assert_eq!(c.text(), "isa=AVX2, threads=2 verbose = 1");
        assert_eq!(
            EmbreeConfig::parse("isa=sse4.2").unwrap().forced_isa(),
            Some(Isa::Sse42)
        );
        assert_eq!(
            EmbreeConfig::parse("isa = sse41").unwrap().forced_isa(),
            Some(Isa::Sse2)
        );
        // Embree would run SSE2 for these without a word.
        for bad in [
            "isa=avx512skx",
            "isa=bogus",
            "max_isa=avx3",
            "isa=",
            "isa=,threads=1",
        ] {
            let e = EmbreeConfig::parse(bad).unwrap_err().to_string();
            assert!(e.contains("no instruction set Embree knows"), "{bad}: {e}");
        }
        // Not raytree's to judge: Embree refuses `threads=abc` itself.
        assert!(EmbreeConfig::parse("threads=abc").is_ok());
        assert_eq!(EmbreeConfig::parse("").unwrap(), EmbreeConfig::default());
    }

    #[test]
    fn the_expected_kernels_follow_isa_and_max_isa() {
        let cpu = Isa::of_cpu();
        assert_eq!(EmbreeConfig::default().expected_isa(), Some(cpu));
        let sse = EmbreeConfig::parse("isa=sse4.2").unwrap();
        assert_eq!(
            sse.expected_isa(),
            Some(Isa::Sse42.min(cpu)).filter(|_| cpu >= Isa::Sse42)
        );
        let capped = EmbreeConfig::parse("max_isa=sse2").unwrap();
        assert_eq!(capped.expected_isa(), Some(Isa::Sse2));
        // In order, as Embree applies them: isa= replaces what max_isa= capped before it.
        let replaced = EmbreeConfig::parse("max_isa=sse2,isa=sse4.2").unwrap();
        assert_eq!(
            replaced.expected_isa(),
            Some(Isa::Sse42.min(cpu)).filter(|_| cpu >= Isa::Sse42)
        );
        assert_eq!(replaced.forced_isa(), Some(Isa::Sse42));
        let recapped = EmbreeConfig::parse("isa=sse4.2 max_isa=sse2").unwrap();
        assert_eq!(recapped.expected_isa(), Some(Isa::Sse2));
        if cpu < Isa::Avx512 {
            assert_eq!(
                EmbreeConfig::parse("isa=avx512").unwrap().expected_isa(),
                None
            );
        }
        assert_eq!(Isa::Avx.native_width(), 8);
        assert!(Isa::Sse42 < Isa::Avx2);
    }
}
