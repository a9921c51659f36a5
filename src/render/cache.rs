//! What the renders of one loaded scene share: the textures' mip pyramids, the environment's
//! coarser levels and its light directions. A render derives them from the scene before (or,
//! for the pyramids, while) it traces; renders of the same scene — the Python package's views
//! of a scene loaded once, the frames of a turntable or an animation — derive the same bits
//! each time, so a [`RenderCache`] kept beside the scene builds each once.
//!
//! A cache answers only for the scene it was first used with: it keeps the addresses of that
//! scene's texture and environment data, and a render of any other scene (or of the same one
//! after its textures or map were replaced) builds its own, uncached. What a pose changes (the
//! geometry, hence the emitting triangles' table) is never cached.

use std::sync::{Arc, Mutex, OnceLock};

use super::environment_mips::EnvironmentMips;
use super::lights::environment::EnvironmentLights;
use super::texture_mips::TextureMips;
use crate::scene::environment::Environment;
use crate::scene::Scene;

/// The derived data renders of one scene share (see the module's documentation).
#[derive(Debug, Default)]
pub struct RenderCache {
    /// The scene's texture data addresses and the pyramids (each built on first use).
    texture_mips: OnceLock<(Vec<usize>, TextureMips)>,
    /// The map's identity and its coarser levels.
    environment_mips: OnceLock<(EnvironmentKey, EnvironmentMips)>,
    /// The map's identity and its light directions, by directions per hit.
    environment_lights: Mutex<Vec<(EnvironmentKey, Arc<EnvironmentLights>)>>,
}

/// What identifies a map: where its texels are, its size, rotation and intensity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct EnvironmentKey {
    texels: usize,
    size: (u32, u32),
    rotation: u32,
    intensity: u32,
    samples: u32,
}

impl EnvironmentKey {
    fn of(env: &Environment, samples: u32) -> EnvironmentKey {
        EnvironmentKey {
            texels: env.texels.as_ptr() as usize,
            size: (env.width, env.height),
            rotation: env.rotation.to_bits(),
            intensity: env.intensity.to_bits(),
            samples,
        }
    }
}

/// The addresses of a scene's texture data, which tell its textures from another scene's.
fn texture_key(scene: &Scene) -> Vec<usize> {
    scene
        .textures
        .iter()
        .map(|t| t.rgba8.as_ptr() as usize)
        .collect()
}

/// A value borrowed from the cache, or built for one render.
pub(crate) enum Shared<'a, T> {
    Cached(&'a T),
    Own(T),
}

impl<T> std::ops::Deref for Shared<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        match self {
            Shared::Cached(t) => t,
            Shared::Own(t) => t,
        }
    }
}

impl RenderCache {
    /// An empty cache.
    pub fn new() -> RenderCache {
        RenderCache::default()
    }

    /// Room for `scene`'s texture pyramids: the cache's own where they are `scene`'s.
    pub(crate) fn texture_mips(&self, scene: &Scene) -> Shared<'_, TextureMips> {
        let key = texture_key(scene);
        let (cached_key, mips) = self
            .texture_mips
            .get_or_init(|| (key.clone(), TextureMips::new(scene.textures.len())));
        if *cached_key == key {
            Shared::Cached(mips)
        } else {
            Shared::Own(TextureMips::new(scene.textures.len()))
        }
    }

    /// The coarser levels of `env`: the cache's own where they are `env`'s.
    pub(crate) fn environment_mips(&self, env: &Environment) -> Shared<'_, EnvironmentMips> {
        let key = EnvironmentKey::of(env, 0);
        let (cached_key, mips) = self
            .environment_mips
            .get_or_init(|| (key, EnvironmentMips::new(env)));
        if *cached_key == key {
            Shared::Cached(mips)
        } else {
            Shared::Own(EnvironmentMips::new(env))
        }
    }

    /// `env`'s light directions for `samples` directions per hit, built once per count.
    pub(crate) fn environment_lights(
        &self,
        env: &Environment,
        samples: u32,
    ) -> Arc<EnvironmentLights> {
        let key = EnvironmentKey::of(env, samples);
        // A poisoned lock only means another render panicked: the list is still whole.
        let mut list = self
            .environment_lights
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some((_, lights)) = list.iter().find(|(k, _)| *k == key) {
            return Arc::clone(lights);
        }
        let lights = Arc::new(EnvironmentLights::new(env, samples));
        // Another map replaces what was kept for the last one.
        list.retain(|(k, _)| k.texels == key.texels && k.size == key.size);
        list.push((key, Arc::clone(&lights)));
        lights
    }

    /// How many texture pyramids and environment direction sets the cache holds (tests).
    pub fn held(&self) -> (usize, usize) {
        let pyramids = self.texture_mips.get().map_or(0, |(_, m)| m.built());
        let lights = self.environment_lights.lock().map_or(0, |list| list.len());
        (pyramids, lights)
    }
}
