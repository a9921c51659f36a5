//! glTF animations as [`Animation`]s: each channel's keyframe times and values read from its
//! sampler's accessors and checked, so that sampling them later cannot fail. A channel that
//! cannot be read (bad accessor, times not increasing, non-finite values) is skipped with a
//! warning naming it: a broken animation does not stop the file's rest pose from rendering.
//! Morph target weight channels are split into one channel per target
//! ([`WeightChannel`]).

use glam::Vec4;
use gltf::animation::{Interpolation as GltfInterpolation, Property as GltfProperty};
use gltf::json::validation::Checked;

use super::{accessor, bounded_name, Context};
use crate::scene::animation::{Animation, Channel, Interpolation, Property, WeightChannel};
use crate::scene::Warnings;

/// Every animation of the file, in file order, named by the file (else `animation N`).
pub(super) fn animations(cx: &Context<'_>, warnings: &mut Warnings) -> Vec<Animation> {
    let mut out = Vec::new();
    for animation in cx.document.animations() {
        let name = match animation.name() {
            Some(n) if !n.is_empty() => bounded_name(n),
            _ => format!("animation {}", animation.index()),
        };
        let bad = |c: usize, why: String| {
            format!(
                "{}: animation {} '{name}' channel {c} skipped: {why}",
                cx.path.display(),
                animation.index()
            )
        };
        let mut channels = Vec::new();
        let mut weights = Vec::new();
        // One warning per clip however many channels fail: the first reason and the count.
        let (mut skipped, mut first) = (0usize, None);
        let raw = &cx.document.as_json().animations[animation.index()].channels;
        let node_count = cx.document.nodes().len();
        for (c, channel) in animation.channels().enumerate() {
            // The gltf crate's validation leaves channel targets unchecked, and its `property()`
            // and `node()` panic on an unknown path or node: read them from the JSON.
            let target = &raw[c].target;
            let (property, node) = match (&target.path, target.node.value()) {
                (_, n) if n >= node_count => {
                    skipped += 1;
                    first.get_or_insert_with(|| {
                        bad(
                            c,
                            format!("target node {n} out of range ({node_count} nodes)"),
                        )
                    });
                    continue;
                }
                (Checked::Invalid, _) => {
                    skipped += 1;
                    first.get_or_insert_with(|| {
                        bad(
                            c,
                            "target path is not translation, rotation, scale or weights".into(),
                        )
                    });
                    continue;
                }
                (Checked::Valid(GltfProperty::MorphTargetWeights), n) => {
                    match read_weights(cx, &channel, n) {
                        Ok(w) => weights.push(w),
                        Err(why) => {
                            skipped += 1;
                            first.get_or_insert_with(|| bad(c, why));
                        }
                    }
                    continue;
                }
                (Checked::Valid(GltfProperty::Translation), n) => (Property::Translation, n),
                (Checked::Valid(GltfProperty::Rotation), n) => (Property::Rotation, n),
                (Checked::Valid(GltfProperty::Scale), n) => (Property::Scale, n),
            };
            let read = || -> Result<Channel, String> {
                let sampler = channel.sampler();
                let interpolation = interpolation(&sampler);
                let times: Vec<f32> =
                    accessor::read_floats::<1>(&sampler.input(), cx.buffers, &cx.budget)
                        .map_err(|e| format!("keyframe times: {e}"))?
                        .into_iter()
                        .map(|[t]| t)
                        .collect();
                let output = sampler.output();
                let values: Vec<Vec4> = match property {
                    Property::Rotation => {
                        accessor::read_floats::<4>(&output, cx.buffers, &cx.budget)
                            .map_err(|e| format!("rotations: {e}"))?
                            .into_iter()
                            .map(Vec4::from)
                            .collect()
                    }
                    _ => accessor::read_floats::<3>(&output, cx.buffers, &cx.budget)
                        .map_err(|e| format!("values: {e}"))?
                        .into_iter()
                        .map(|[x, y, z]| Vec4::new(x, y, z, 0.0))
                        .collect(),
                };
                let channel = Channel {
                    node,
                    property,
                    interpolation,
                    times,
                    values,
                };
                channel.validate().map_err(|e| e.to_string())?;
                Ok(channel)
            };
            match read() {
                Ok(ch) => channels.push(ch),
                Err(why) => {
                    skipped += 1;
                    first.get_or_insert_with(|| bad(c, why));
                }
            }
        }
        if let Some(first) = first {
            let more = match skipped {
                1 => String::new(),
                n => format!(" ({} more channels of this clip skipped too)", n - 1),
            };
            warnings.messages.push(format!("{first}{more}"));
        }
        out.push(Animation {
            name,
            channels,
            weights,
        });
    }
    out
}

fn interpolation(sampler: &gltf::animation::Sampler<'_>) -> Interpolation {
    match sampler.interpolation() {
        GltfInterpolation::Step => Interpolation::Step,
        GltfInterpolation::Linear => Interpolation::Linear,
        GltfInterpolation::CubicSpline => Interpolation::CubicSpline,
    }
}

/// A weights channel of node `node`: as many weights per keyframe as its mesh has targets.
fn read_weights(
    cx: &Context<'_>,
    channel: &gltf::animation::Channel<'_>,
    node: usize,
) -> Result<WeightChannel, String> {
    let targets = cx
        .document
        .nodes()
        .nth(node)
        .and_then(|n| n.mesh())
        .and_then(|m| m.primitives().map(|p| p.morph_targets().len()).max())
        .unwrap_or(0);
    if targets == 0 {
        return Err("drives the weights of a node without morph targets".into());
    }
    let sampler = channel.sampler();
    let times: Vec<f32> = accessor::read_floats::<1>(&sampler.input(), cx.buffers, &cx.budget)
        .map_err(|e| format!("keyframe times: {e}"))?
        .into_iter()
        .map(|[t]| t)
        .collect();
    let values: Vec<f32> = accessor::read_floats::<1>(&sampler.output(), cx.buffers, &cx.budget)
        .map_err(|e| format!("weights: {e}"))?
        .into_iter()
        .map(|[w]| w)
        .collect();
    WeightChannel::new(node, interpolation(&sampler), times, targets, &values)
        .map_err(|e| e.to_string())
}
