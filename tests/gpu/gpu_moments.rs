//! The GPU extractor (`shaders/moments.wgsl`) against the CPU extractor,
//! the reference: on the same rendered views — the `paper` scene at the
//! golden images' times and random arm states of `paper` and `large` —
//! every blob's centroid agrees within 1e-3 px and its area within 1e-3
//! px², or the GPU path says the view needs the CPU.

use rand::SeedableRng;
use stereoservo::Scenario;
use stereoservo::render::Scene;
use stereoservo::render::camera::stereo_views;
use stereoservo::render::moments::{GpuMoments, blobs_from_moments};
use stereoservo::sim::world_at;
use stereoservo::world::WorldSnapshot;

use crate::common;

/// Tolerances: the GPU rounds α to 1/4096 per pixel (errors ≤ 1/8192,
/// unbiased), and only the rim's pixels have fractional α. The centroid
/// moves by ~1e-5 px, so 1e-3 px (the bar) leaves two orders of
/// magnitude; the area can differ by at most (rim pixels)/8192, the rim
/// being no longer than the perimeter of the blob's disc, 2√(π·area).
const CENTROID_TOL_PX: f64 = 1e-3;

fn area_tol_px2(area: f64) -> f64 {
    2.0 * (std::f64::consts::PI * area).sqrt() / 8192.0 + 1e-9
}

struct Tally {
    views: usize,
    blobs: usize,
    cpu_fallbacks: usize,
    worst_centroid: f64,
}

fn compare(sc: &Scenario, worlds: &[WorldSnapshot], tally: &mut Tally) {
    let ctx = common::gpu().expect("checked by the caller");
    let intr = *sc.intrinsics();
    let (mut renderer, mut cpu) = crate::measuring(&ctx, sc);
    let mut gpu = GpuMoments::new(&ctx, &renderer, &cpu).unwrap();
    for world in worlds {
        let scene = Scene::from_world(sc, world);
        let specs = stereo_views(&intr, sc.mount().baseline, &world.cameras);
        let images = renderer.render(&ctx, &scene, &specs).unwrap().to_vec();
        let moments = gpu.measure(&ctx, specs.len()).unwrap();
        for (k, (img, m)) in images.iter().zip(&moments).enumerate() {
            tally.views += 1;
            let reference = cpu.extract(&img.view(), &intr);
            let settled = blobs_from_moments(m, cpu.params().min_pixels, &intr);
            tally.cpu_fallbacks += settled.needs_cpu.len();
            let unsettled: Vec<usize> = settled.needs_cpu.iter().map(|n| n.robot()).collect();
            let fast = settled.blobs;
            let reference: Vec<_> = reference
                .into_iter()
                .filter(|b| !unsettled.contains(&b.robot))
                .collect();
            let robots = |b: &[stereoservo::vision::extract::Blob]| b.iter().map(|b| b.robot).collect::<Vec<_>>();
            assert_eq!(
                robots(&fast),
                robots(&reference),
                "t = {} view {k}: different robots",
                world.t
            );
            for (f, r) in fast.iter().zip(&reference) {
                let d = (f.u - r.u).hypot(f.v - r.v);
                assert!(
                    d < CENTROID_TOL_PX,
                    "t = {} view {k} robot {}: GPU ({}, {}) vs CPU ({}, {})",
                    world.t,
                    r.robot,
                    f.u,
                    f.v,
                    r.u,
                    r.v
                );
                assert!(
                    (f.area_px - r.area_px).abs() <= area_tol_px2(r.area_px),
                    "area {} vs {}",
                    f.area_px,
                    r.area_px
                );
                assert_eq!((f.bbox, f.touches_border), (r.bbox, r.touches_border));
                tally.worst_centroid = tally.worst_centroid.max(d);
                tally.blobs += 1;
            }
        }
    }
}

#[test]
fn gpu_and_cpu_extractors_agree_within_a_thousandth_of_a_pixel() {
    if common::gpu().is_none() {
        return;
    }
    let mut tally = Tally {
        views: 0,
        blobs: 0,
        cpu_fallbacks: 0,
        worst_centroid: 0.0,
    };
    let paper = Scenario::paper();
    let mut worlds: Vec<WorldSnapshot> = [0.0, 1.0, 5.0].iter().map(|&t| world_at(&paper, t).unwrap()).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    worlds.extend((0..12).map(|_| common::random_world(&paper, &mut rng, 0.4)));
    compare(&paper, &worlds, &mut tally);
    let large = Scenario::from_builtin("large").unwrap();
    compare(
        &large,
        &[world_at(&large, 0.0).unwrap(), world_at(&large, 0.5).unwrap()],
        &mut tally,
    );
    eprintln!(
        "{} views, {} blobs compared (worst centroid difference {:.2e} px), {} blobs left to the CPU",
        tally.views, tally.blobs, tally.worst_centroid, tally.cpu_fallbacks
    );
    assert!(tally.blobs > 300, "too few blobs compared: {}", tally.blobs);
    assert!(
        tally.cpu_fallbacks * 10 < tally.blobs,
        "{} blobs left to the CPU beside {} settled by the moments",
        tally.cpu_fallbacks,
        tally.blobs
    );
}
