//! `raytree bench` through the binary: a tiny frame of the bunny, both backends, JSON.

mod common;

#[test]
fn bench_json_has_both_backends_rates_efficiency_and_memory() {
    let scene = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let o = common::raytree(&[
        "bench",
        scene.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "36",
        "--repeat",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    // The scene's own memory: held and peak, per triangle stored once, in a plausible range
    // (positions, normals, indices, Embree's copies and BVH: tens to hundreds of bytes).
    let m = &r["scene_memory"];
    assert_eq!(m["unique_triangles"].as_u64(), Some(69_451));
    let held = m["held_bytes_per_triangle"].as_f64().unwrap();
    let peak = m["peak_bytes_per_triangle"].as_f64().unwrap();
    assert!((40.0..400.0).contains(&held) && peak >= held, "{m}");
    let backends = r["backends"].as_array().unwrap();
    let names: Vec<&str> = backends
        .iter()
        .map(|b| b["backend"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["embree", "obvhs"]);
    let kinds = [
        "primary_single",
        "primary_packet8",
        "incoherent",
        "shadow_single",
        "shadow_packet8",
    ];
    for b in backends {
        let builds = b["builds"].as_array().unwrap();
        assert_eq!(builds.len(), 3);
        assert!(builds.iter().all(|x| x["seconds"].as_f64().unwrap() > 0.0));
        let queries = b["queries"].as_array().unwrap();
        let got: Vec<&str> = queries
            .iter()
            .map(|q| q["kind"].as_str().unwrap())
            .collect();
        assert_eq!(got, kinds);
        for q in queries {
            assert!(q["rays"].as_u64().unwrap() > 0, "{q}");
            assert!(q["mrays_per_s"].as_f64().unwrap() > 0.0, "{q}");
        }
        assert!(b["render"]["mrays_per_s"].as_f64().unwrap() > 0.0);
        assert!(b["render"]["rays"]["primary"].as_u64().unwrap() == 64 * 36);
        let e = b["efficiency"].as_f64().unwrap();
        assert!(e > 0.0 && e.is_finite(), "{e}");
        assert!(b["efficiency_vs_ray_sets"].as_f64().unwrap() > 0.0);
        // The replay holds exactly the render's rays.
        assert_eq!(b["replay"]["matches_render"], true, "{}", b["replay"]);
        assert_eq!(
            b["replay"]["rays"].as_u64(),
            b["render"]["total_rays"].as_u64()
        );
    }
    // Both backends traced the same ray sets and agree on almost every hit.
    let hits = |b: &serde_json::Value, k: usize| b["queries"][k]["hits"].as_u64().unwrap() as i64;
    for (k, kind) in kinds.iter().enumerate() {
        let (e, o) = (hits(&backends[0], k), hits(&backends[1], k));
        assert!((e - o).abs() <= 2, "{kind}: {e} vs {o}");
    }
    assert_eq!(r["ray_sets"]["primary"].as_u64(), Some(64 * 36));
    assert!(r["ratios"].as_array().unwrap().len() >= 9);
    assert!(r["peak_memory_bytes"].as_u64().unwrap() > 0);
    assert!(r["threads"].as_u64().unwrap() >= 1);
    assert!(!r["machine"]["cpu"].as_str().unwrap().is_empty());
}

#[test]
fn bench_on_a_missing_scene_fails_like_render() {
    let o = common::raytree(&["bench", "no/such/scene.obj", "--repeat", "1"]);
    assert_eq!(o.status.code(), Some(3), "{}", common::stderr(&o));
    assert!(common::stderr(&o).contains("no/such/scene.obj"));
}
