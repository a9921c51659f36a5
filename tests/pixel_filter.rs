//! The pixel filter (`--filter`): where a pixel's samples land. A bright half-plane's edge
//! through the middle of the frame: under the box filter the first column right of the edge
//! sees none of it; under Blackman–Harris (Cycles' default, ± 1.5 px) it takes part of the
//! light, two columns on none, the columns either side share one pixel's worth of it (the
//! window is symmetric), and a crop renders its pixels bit for bit as the full frame does.

mod common;

use common::settings;
use glam::Vec3;
use raytree::render::pixel_filter::PixelFilter;
use raytree::render::{render, CameraProjection, RenderCamera, RenderSettings, TraceSettings};
use raytree::scene::Material;

const W: u32 = 16;

/// An emitting square covering x < 0 of the view, the camera looking at its edge.
fn half_plane(filter: PixelFilter, crop: Option<raytree::film::Window>) -> Vec<f32> {
    let glow = Material {
        name: "glow".into(),
        ambient: Vec3::ZERO,
        diffuse: Vec3::ZERO,
        specular: Vec3::ZERO,
        emission: Vec3::ONE,
        illum: Some(1),
        ..Default::default()
    };
    let scene = common::material_scene(vec![(
        common::quad(
            Vec3::new(-10.0, -10.0, 0.0),
            Vec3::new(0.0, -10.0, 0.0),
            Vec3::new(0.0, 10.0, 0.0),
            Vec3::new(-10.0, 10.0, 0.0),
        ),
        glow,
    )]);
    let camera = RenderCamera::look_at(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.2 },
    )
    .unwrap();
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        ..Default::default()
    };
    let s = RenderSettings {
        spp: 64,
        filter,
        crop,
        ..settings(W, W, trace)
    };
    let accel = common::accel(&scene);
    let (film, _) = render(&scene, &accel, &camera, &[], &s).unwrap();
    let (fw, fh) = (film.width(), film.height());
    (0..fw * fh)
        .map(|i| film.pixel(i % fw, i / fw).color[0])
        .collect()
}

#[test]
fn blackman_harris_spreads_an_edge_over_its_width_and_the_box_keeps_it_in_the_pixel() {
    let row = 8;
    let at = |px: &[f32], x: u32| px[(row * W + x) as usize];
    let (left, right) = (W / 2 - 1, W / 2);
    let boxed = half_plane(PixelFilter::Box, None);
    assert_eq!(at(&boxed, left), 1.0);
    assert_eq!(at(&boxed, right), 0.0);
    let soft = half_plane(PixelFilter::BlackmanHarris, None);
    assert!(
        at(&soft, right) > 0.03 && at(&soft, right) < 0.5,
        "{}",
        at(&soft, right)
    );
    assert!(
        at(&soft, left) > 0.5 && at(&soft, left) < 0.97,
        "{}",
        at(&soft, left)
    );
    assert!(
        (at(&soft, left) + at(&soft, right) - 1.0).abs() < 0.05,
        "{} + {}",
        at(&soft, left),
        at(&soft, right)
    );
    assert_eq!(at(&soft, right + 2), 0.0, "beyond the window");
    assert_eq!(at(&soft, left - 2), 1.0, "beyond the window");
    // A crop around the edge is the full frame's pixels, bit for bit.
    let window = raytree::film::Window {
        x0: 5,
        y0: 6,
        x1: 11,
        y1: 10,
    };
    let crop = half_plane(PixelFilter::BlackmanHarris, Some(window));
    let cw = window.x1 - window.x0;
    for y in window.y0..window.y1 {
        for x in window.x0..window.x1 {
            let full = soft[(y * W + x) as usize];
            let part = crop[((y - window.y0) * cw + x - window.x0) as usize];
            assert_eq!(part.to_bits(), full.to_bits(), "pixel {x},{y}");
        }
    }
}
