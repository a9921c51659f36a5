//! Rendering defaults the file carries: `extras.raytree` of the scene that is shown, else of
//! `asset`.
//!
//! ```json
//! "extras": {"raytree": {"attenuation": [1, 0, 0.01], "background": [0.1, 0.1, 0.2],
//!                        "ambient": [0.05, 0.05, 0.05]}}
//! ```
//!
//! Every key is optional. The object of the shown scene (the default scene, else the first — the
//! one whose nodes are placed) is used when it has one, otherwise the asset's; the two are not
//! merged. Each value must be an array of three finite, non-negative numbers, and attenuation
//! must not be all zero (f(d) = 1 / (a0 + a1 d + a2 d²) would divide by zero); anything else is a
//! [`LoadError::Invalid`] naming the file and the key. Unknown keys are warnings.

use glam::Vec3;
use serde_json::Value;

use super::Context;
use crate::scene::{LoadError, SceneSettings, Warnings};

/// The keys of `extras.raytree`.
const KEYS: [&str; 3] = ["attenuation", "background", "ambient"];

/// Reads the settings of the shown scene, else of the asset; all `None` when neither has any.
pub(super) fn settings(
    cx: &Context<'_>,
    warnings: &mut Warnings,
) -> Result<SceneSettings, LoadError> {
    let doc = cx.document;
    let shown = doc.default_scene().or_else(|| doc.scenes().next());
    if let Some(scene) = shown {
        let place = format!("scenes[{}].extras.raytree", scene.index());
        if let Some(raytree) = raytree_object(cx, scene.extras(), &place)? {
            return parse(cx, &raytree, &place, warnings);
        }
    }
    let place = "asset.extras.raytree";
    match raytree_object(cx, &doc.as_json().asset.extras, place)? {
        Some(raytree) => parse(cx, &raytree, place, warnings),
        None => Ok(SceneSettings::default()),
    }
}

/// The `raytree` member of an `extras` value, when there is one. Extras that are not an object
/// belong to other tools and are ignored; a `raytree` member that is not an object is an error.
fn raytree_object(
    cx: &Context<'_>,
    extras: &gltf::json::Extras,
    place: &str,
) -> Result<Option<serde_json::Map<String, Value>>, LoadError> {
    let Some(raw) = extras else {
        return Ok(None);
    };
    // The raw value came out of the document's JSON, so it parses; be safe anyway.
    let value: Value = serde_json::from_str(raw.get())
        .map_err(|e| LoadError::invalid(cx.path, format!("{place}: {e}")))?;
    match value.get("raytree") {
        None => Ok(None),
        Some(Value::Object(map)) => Ok(Some(map.clone())),
        Some(other) => Err(LoadError::invalid(
            cx.path,
            format!("{place}: expected an object, found {}", kind(other)),
        )),
    }
}

fn parse(
    cx: &Context<'_>,
    raytree: &serde_json::Map<String, Value>,
    place: &str,
    warnings: &mut Warnings,
) -> Result<SceneSettings, LoadError> {
    for key in raytree.keys().filter(|k| !KEYS.contains(&k.as_str())) {
        warnings.messages.push(format!(
            "{place}.{key}: unknown setting ignored (known: {})",
            KEYS.join(", ")
        ));
    }
    let triple = |key: &str| -> Result<Option<[f32; 3]>, LoadError> {
        raytree
            .get(key)
            .map(|v| {
                non_negative_triple(v)
                    .map_err(|why| LoadError::invalid(cx.path, format!("{place}.{key}: {why}")))
            })
            .transpose()
    };
    let attenuation = triple("attenuation")?;
    if attenuation == Some([0.0; 3]) {
        return Err(LoadError::invalid(
            cx.path,
            format!(
                "{place}.attenuation: [0, 0, 0] makes 1 / (a0 + a1 d + a2 d²) infinite; \
                 use [1, 0, 0] for no attenuation"
            ),
        ));
    }
    Ok(SceneSettings {
        attenuation,
        background: triple("background")?.map(Vec3::from_array),
        ambient: triple("ambient")?.map(Vec3::from_array),
    })
}

/// Three finite, non-negative numbers (finite also as `f32`).
fn non_negative_triple(v: &Value) -> Result<[f32; 3], String> {
    let items = v
        .as_array()
        .ok_or_else(|| format!("expected an array of 3 numbers, found {}", kind(v)))?;
    if items.len() != 3 {
        return Err(format!(
            "expected an array of 3 numbers, found {} elements",
            items.len()
        ));
    }
    let mut out = [0.0f32; 3];
    for (i, (slot, item)) in out.iter_mut().zip(items).enumerate() {
        let x = item
            .as_f64()
            .ok_or_else(|| format!("element {i} is {}, not a number", kind(item)))?;
        let x32 = x as f32;
        if !x32.is_finite() {
            return Err(format!("element {i} ({x}) is not a finite 32-bit number"));
        }
        if x32 < 0.0 {
            return Err(format!("element {i} ({x}) is negative"));
        }
        *slot = x32;
    }
    Ok(out)
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triples_must_be_three_finite_non_negative_numbers() {
        let ok = serde_json::json!([1, 0.5, 0]);
        assert_eq!(non_negative_triple(&ok).unwrap(), [1.0, 0.5, 0.0]);
        for (bad, why) in [
            (serde_json::json!([1, 2]), "2 elements"),
            (serde_json::json!([1, 2, 3, 4]), "4 elements"),
            (serde_json::json!([1, -2, 3]), "negative"),
            (serde_json::json!([1, 1e300, 3]), "finite"),
            (serde_json::json!([1, "2", 3]), "not a number"),
            (serde_json::json!({"a": 1}), "an object"),
            (serde_json::json!(null), "null"),
        ] {
            let e = non_negative_triple(&bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
