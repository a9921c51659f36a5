//! Keyframe animation of node transforms, as glTF 2.0 defines it (§3.11 "Animations" and
//! Appendix C "Interpolation"): the format-independent half of animated scenes. A
//! [`Channel`] drives one property (translation, rotation or scale) of one node through
//! keyframes; [`Channel::sample`] gives its value at a time.
//!
//! - `STEP`: the value of the last keyframe at or before the time.
//! - `LINEAR`: componentwise lerp for translation and scale; for rotations a spherical
//!   linear interpolation (slerp) along the shorter arc, as the specification asks.
//! - `CUBICSPLINE`: cubic Hermite splines whose keyframes hold (in-tangent, value,
//!   out-tangent); tangents are scaled by the keyframe interval, rotations are normalized
//!   after interpolation.
//!
//! Before the first keyframe the first value holds, after the last the last one: glTF's
//! clips do not loop by themselves.

use glam::{Quat, Vec3, Vec4};

/// The node property a channel drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Property {
    Translation,
    /// A unit quaternion (x, y, z, w).
    Rotation,
    Scale,
    /// One morph target weight (x).
    Weight,
}

/// How values between keyframes are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

/// One animated property of one node.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The node it animates (glTF node index).
    pub node: usize,
    pub property: Property,
    pub interpolation: Interpolation,
    /// Keyframe times in seconds, strictly increasing.
    pub times: Vec<f32>,
    /// Per keyframe one value, or for `CubicSpline` three (in-tangent, value, out-tangent);
    /// xyz for translation and scale (w unused), xyzw for rotations.
    pub values: Vec<Vec4>,
}

/// The channels of one node's morph target weights (a glTF `weights` channel, split at load
/// into one [`Property::Weight`] channel per target, each the target's keyframes).
#[derive(Debug, Clone, PartialEq)]
pub struct WeightChannel {
    /// The node whose mesh's weights it drives (glTF node index).
    pub node: usize,
    pub targets: Vec<Channel>,
}

impl WeightChannel {
    /// Splits a glTF weights sampler's output (`targets` values per keyframe; for
    /// `CubicSpline` per keyframe the in-tangents, the values, then the out-tangents) into
    /// one checked channel per target.
    pub fn new(
        node: usize,
        interpolation: Interpolation,
        times: Vec<f32>,
        targets: usize,
        values: &[f32],
    ) -> Result<WeightChannel, ChannelError> {
        let per = match interpolation {
            Interpolation::CubicSpline => 3,
            _ => 1,
        };
        let expected = times.len() * per * targets;
        if values.len() != expected {
            return Err(ChannelError::ValueCount {
                times: times.len(),
                expected,
                values: values.len(),
            });
        }
        let targets = (0..targets)
            .map(|w| {
                let c = Channel {
                    node,
                    property: Property::Weight,
                    interpolation,
                    times: times.clone(),
                    values: (0..times.len() * per)
                        .map(|i| Vec4::new(values[i * targets + w], 0.0, 0.0, 0.0))
                        .collect(),
                };
                c.validate().map(|()| c)
            })
            .collect::<Result<_, _>>()?;
        Ok(WeightChannel { node, targets })
    }

    /// The weights at `t` seconds, into `out` (as many as both have).
    pub fn sample(&self, t: f32, out: &mut [f32]) {
        for (slot, c) in out.iter_mut().zip(&self.targets) {
            *slot = c.sample(t).x;
        }
    }

    /// The keyframe times (every target's are the same).
    pub fn times(&self) -> &[f32] {
        self.targets.first().map_or(&[], |c| &c.times)
    }
}

/// A named set of channels played together (a glTF animation).
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    pub name: String,
    pub channels: Vec<Channel>,
    /// Its channels of morph target weights.
    pub weights: Vec<WeightChannel>,
}

impl Animation {
    /// The time of the last keyframe over all channels: the clip's length.
    pub fn duration(&self) -> f32 {
        self.channels
            .iter()
            .filter_map(|c| c.times.last().copied())
            .chain(
                self.weights
                    .iter()
                    .filter_map(|c| c.times().last().copied()),
            )
            .fold(0.0, f32::max)
    }
}

/// Why a channel cannot be sampled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChannelError {
    #[error("a channel needs at least one keyframe")]
    NoKeyframes,
    #[error("keyframe times must be finite and strictly increasing (time {index} is {time})")]
    BadTimes { index: usize, time: f32 },
    #[error("{times} keyframes need {expected} values, the channel has {values}")]
    ValueCount {
        times: usize,
        expected: usize,
        values: usize,
    },
    #[error("keyframe value {index} is not finite")]
    NonFinite { index: usize },
}

impl Channel {
    /// Checks what [`Channel::sample`] relies on: keyframes present, times finite and strictly
    /// increasing, the value count matching the interpolation, every value finite.
    pub fn validate(&self) -> Result<(), ChannelError> {
        if self.times.is_empty() {
            return Err(ChannelError::NoKeyframes);
        }
        let mut before = f32::NEG_INFINITY;
        for (index, &time) in self.times.iter().enumerate() {
            if !time.is_finite() || time <= before {
                return Err(ChannelError::BadTimes { index, time });
            }
            before = time;
        }
        let per_key = match self.interpolation {
            Interpolation::CubicSpline => 3,
            _ => 1,
        };
        let expected = self.times.len() * per_key;
        if self.values.len() != expected {
            return Err(ChannelError::ValueCount {
                times: self.times.len(),
                expected,
                values: self.values.len(),
            });
        }
        if let Some(index) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(ChannelError::NonFinite { index });
        }
        Ok(())
    }

    /// The keyframe value `k` (the middle of a cubic keyframe's three).
    fn value(&self, k: usize) -> Vec4 {
        match self.interpolation {
            Interpolation::CubicSpline => self.values[3 * k + 1],
            _ => self.values[k],
        }
    }

    /// The property's value at time `t` seconds: xyz for translation and scale, a unit
    /// quaternion for rotations. The channel must be [valid](Channel::validate).
    pub fn sample(&self, t: f32) -> Vec4 {
        let times = &self.times;
        let last = times.len() - 1;
        // The interval [times[k], times[k + 1]) holding t; clamped at both ends.
        if t.is_nan() || t <= times[0] {
            return self.finish(self.value(0));
        }
        if t >= times[last] {
            return self.finish(self.value(last));
        }
        let k = times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (times[k], times[k + 1]);
        let dt = t1 - t0;
        let s = ((t - t0) / dt).clamp(0.0, 1.0);
        let v = match self.interpolation {
            Interpolation::Step => self.value(k),
            Interpolation::Linear => {
                let (a, b) = (self.value(k), self.value(k + 1));
                if self.property == Property::Rotation {
                    return Vec4::from(slerp(Quat::from_vec4(a), Quat::from_vec4(b), s));
                }
                a.lerp(b, s)
            }
            Interpolation::CubicSpline => {
                // glTF Appendix C: p(s) = (2s³ − 3s² + 1) v_k + (s³ − 2s² + s) dt b_k
                //                        + (−2s³ + 3s²) v_k+1 + (s³ − s²) dt a_k+1,
                // b_k the out-tangent of keyframe k, a_k+1 the in-tangent of k + 1.
                let (v0, b0) = (self.values[3 * k + 1], self.values[3 * k + 2]);
                let (a1, v1) = (self.values[3 * (k + 1)], self.values[3 * (k + 1) + 1]);
                let (s2, s3) = (s * s, s * s * s);
                v0 * (2.0 * s3 - 3.0 * s2 + 1.0)
                    + b0 * (dt * (s3 - 2.0 * s2 + s))
                    + v1 * (-2.0 * s3 + 3.0 * s2)
                    + a1 * (dt * (s3 - s2))
            }
        };
        self.finish(v)
    }

    /// Rotations leave as unit quaternions (a cubic spline or a file's rounding does not keep
    /// them so); other properties as they are.
    fn finish(&self, v: Vec4) -> Vec4 {
        if self.property == Property::Rotation && v.length_squared() > 0.0 {
            v.normalize()
        } else {
            v
        }
    }
}

/// Spherical linear interpolation from `a` to `b` along the shorter arc (glTF Appendix C);
/// nearly equal rotations fall back to a normalized lerp, which is exact in the limit.
pub fn slerp(a: Quat, mut b: Quat, s: f32) -> Quat {
    let mut d = a.dot(b);
    if d < 0.0 {
        b = -b;
        d = -d;
    }
    if d > 0.9995 {
        return Quat::from_vec4(Vec4::from(a).lerp(Vec4::from(b), s)).normalize();
    }
    let theta = d.clamp(-1.0, 1.0).acos();
    let sin = theta.sin();
    let wa = ((1.0 - s) * theta).sin() / sin;
    let wb = (s * theta).sin() / sin;
    Quat::from_vec4(Vec4::from(a) * wa + Vec4::from(b) * wb).normalize()
}

/// A node's local transform parts as glTF stores them (translation, rotation, scale), with
/// the channels of an animation applied at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trs {
    pub translation: Vec3,
    pub rotation: Quat,
    pub scale: Vec3,
}

impl Trs {
    /// `self` with `channel`'s value at `t` in place of the property it drives.
    pub fn with(mut self, channel: &Channel, t: f32) -> Trs {
        let v = channel.sample(t);
        match channel.property {
            Property::Translation => self.translation = v.truncate(),
            Property::Rotation => self.rotation = Quat::from_vec4(v),
            Property::Scale => self.scale = v.truncate(),
            // Weights move vertices, not nodes (crate::scene::deform).
            Property::Weight => {}
        }
        self
    }

    /// T · R · S, the node's local matrix.
    pub fn matrix(&self) -> glam::Mat4 {
        glam::Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// A node's local transform as the file gives it: a matrix (which glTF does not let
/// animations drive) or TRS parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Local {
    Matrix(glam::Mat4),
    Trs(Trs),
}

impl Local {
    /// The local matrix.
    pub fn matrix(&self) -> glam::Mat4 {
        match self {
            Local::Matrix(m) => *m,
            Local::Trs(t) => t.matrix(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(
        property: Property,
        interpolation: Interpolation,
        times: &[f32],
        values: &[[f32; 4]],
    ) -> Channel {
        Channel {
            node: 0,
            property,
            interpolation,
            times: times.to_vec(),
            values: values.iter().map(|&v| Vec4::from(v)).collect(),
        }
    }

    fn close(a: Vec4, b: Vec4) -> bool {
        (a - b).abs().max_element() < 1e-5
    }

    #[test]
    fn step_holds_the_last_keyframe_and_clamps_at_both_ends() {
        let c = channel(
            Property::Translation,
            Interpolation::Step,
            &[1.0, 2.0, 4.0],
            &[
                [0.0, 0.0, 0.0, 0.0],
                [1.0, 2.0, 3.0, 0.0],
                [5.0, 5.0, 5.0, 0.0],
            ],
        );
        c.validate().unwrap();
        assert_eq!(c.sample(0.0), Vec4::ZERO);
        assert_eq!(c.sample(1.999), Vec4::ZERO);
        assert_eq!(c.sample(2.0), Vec4::new(1.0, 2.0, 3.0, 0.0));
        assert_eq!(c.sample(3.9), Vec4::new(1.0, 2.0, 3.0, 0.0));
        assert_eq!(c.sample(100.0), Vec4::splat(5.0).truncate().extend(0.0));
        assert_eq!(c.sample(f32::NAN), Vec4::ZERO);
    }

    #[test]
    fn linear_lerps_translation_and_slerps_rotation_along_the_short_arc() {
        let c = channel(
            Property::Scale,
            Interpolation::Linear,
            &[0.0, 2.0],
            &[[1.0, 1.0, 1.0, 0.0], [3.0, 5.0, 1.0, 0.0]],
        );
        assert!(close(c.sample(0.5), Vec4::new(1.5, 2.0, 1.0, 0.0)));
        // A quarter turn about +Y, from the identity; halfway is an eighth turn.
        let q = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let r = channel(
            Property::Rotation,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[[0.0, 0.0, 0.0, 1.0], q.to_array()],
        );
        let half = Quat::from_rotation_y(std::f32::consts::FRAC_PI_4);
        assert!(close(r.sample(0.5), Vec4::from(half)));
        // The same end rotation written as −q (equal as a rotation) takes the same short arc.
        let neg = channel(
            Property::Rotation,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[[0.0, 0.0, 0.0, 1.0], (-q).to_array()],
        );
        assert!(close(neg.sample(0.5), Vec4::from(half)));
    }

    #[test]
    fn cubic_spline_is_the_hermite_curve_of_appendix_c() {
        // One component, keyframes at 1 s and 3 s: values 0 and 10, out-tangent 2 at the
        // first, in-tangent −4 at the second (units per second). At s = 1/2 (t = 2 s, dt = 2):
        // 0.5·0 + 0.125·2·2 + 0.5·10 + (−0.125)·2·(−4) = 0.5 + 5 + 1 = 6.5.
        let c = channel(
            Property::Translation,
            Interpolation::CubicSpline,
            &[1.0, 3.0],
            &[
                [9.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0, 0.0],
                [-4.0, 0.0, 0.0, 0.0],
                [10.0, 0.0, 0.0, 0.0],
                [9.0, 0.0, 0.0, 0.0],
            ],
        );
        c.validate().unwrap();
        assert!((c.sample(2.0).x - 6.5).abs() < 1e-5);
        // At the keyframes the values themselves; outside, clamped (tangents unused).
        assert_eq!(c.sample(1.0).x, 0.0);
        assert_eq!(c.sample(3.0).x, 10.0);
        assert_eq!(c.sample(-1.0).x, 0.0);
    }

    #[test]
    fn bad_channels_are_refused_with_the_reason() {
        let base = channel(
            Property::Translation,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[[0.0; 4], [1.0; 4]],
        );
        let with = |f: &dyn Fn(&mut Channel)| {
            let mut c = base.clone();
            f(&mut c);
            c.validate().unwrap_err()
        };
        assert_eq!(with(&|c| c.times.clear()), ChannelError::NoKeyframes);
        assert!(matches!(
            with(&|c| c.times[1] = 0.0),
            ChannelError::BadTimes { index: 1, .. }
        ));
        assert!(matches!(
            with(&|c| c.times[0] = f32::NAN),
            ChannelError::BadTimes { index: 0, .. }
        ));
        assert!(matches!(
            with(&|c| c.interpolation = Interpolation::CubicSpline),
            ChannelError::ValueCount { expected: 6, .. }
        ));
        assert_eq!(
            with(&|c| c.values[1].y = f32::INFINITY),
            ChannelError::NonFinite { index: 1 }
        );
    }

    #[test]
    fn trs_takes_the_sampled_property_and_composes_t_r_s() {
        let rest = Trs {
            translation: Vec3::new(1.0, 0.0, 0.0),
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
        };
        let c = channel(
            Property::Scale,
            Interpolation::Step,
            &[0.0],
            &[[2.0, 2.0, 2.0, 0.0]],
        );
        let m = rest.with(&c, 5.0).matrix();
        assert!(m
            .transform_point3(Vec3::new(1.0, 1.0, 1.0))
            .abs_diff_eq(Vec3::new(3.0, 2.0, 2.0), 1e-6));
    }
}
