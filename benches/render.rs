//! Camera cost: render + read-back of the eye-in-hand view at the scenario start, for each
//! shipped scene at 640x480 and 320x240; of the goal view (the camera at the goal object's grasp
//! pose, the close-up the grasp phase sees) at 320x240; and of one Bumblebee2 stereo pair (left +
//! right) in the kitchen at 648x488 and 324x244. Prints frames (pairs) per second, with and
//! without the depth image, besides criterion's report.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use wmra::backend::sim::render::{render_world, CameraView, RenderScene, Renderer};
use wmra::backend::sim::scene::Scenario;
use wmra::backend::sim::SimWorld;
use wmra::model::RobotModel;
use wmra::trial::grasp_plan::grasp_plan;

const SCENES: [&str; 3] = ["kitchen", "obstacle", "shelf"];
const SIZES: [(u32, u32); 2] = [(640, 480), (320, 240)];
const STEREO_SIZES: [(u32, u32); 2] = [(648, 488), (324, 244)];

struct Setup {
    model: RobotModel,
    scenario: Scenario,
    world: SimWorld,
    scene: RenderScene,
}

fn setup(renderer: &Renderer, name: &str) -> Setup {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let scenario = Scenario::load(&dir.join(format!("{name}.toml"))).expect("scene loads");
    let model = RobotModel::load_default().expect("model loads");
    let world = SimWorld::new(&model, &scenario).expect("world builds");
    let scene = RenderScene::new(renderer, &model, &scenario, &dir).expect("render scene builds");
    Setup {
        model,
        scenario,
        world,
        scene,
    }
}

fn view(s: &Setup, optical: &str, (w, h): (u32, u32)) -> CameraView {
    CameraView {
        pose_in_world: s.world.frame_pose(&s.model, optical).expect("camera pose"),
        intrinsics: s.model.sensors.camera(optical).expect("camera").intrinsics,
        width_px: w,
        height_px: h,
    }
}

/// The eye camera at the goal object's grasp pose (approached from the scenario's start).
fn goal_view(s: &Setup, (w, h): (u32, u32)) -> CameraView {
    let goal = s.scenario.goal().expect("scene has a goal");
    let pose = s.world.object_pose(&goal.id).expect("goal pose");
    let start = [s.scenario.start.x_m, s.scenario.start.y_m];
    let plan = grasp_plan(&s.model, goal, &pose, start).expect("goal graspable");
    CameraView {
        pose_in_world: plan.camera_in_world,
        ..view(s, "camera_optical", (w, h))
    }
}

fn render(c: &mut Criterion) {
    let mut renderer = Renderer::new().unwrap_or_else(|e| panic!("{e}"));
    println!("render: adapter {}", renderer.adapter_info());
    for name in SCENES {
        let s = setup(&renderer, name);
        let views = SIZES
            .iter()
            .map(|&size| {
                (
                    format!("{}x{}", size.0, size.1),
                    view(&s, "camera_optical", size),
                )
            })
            .chain([("goal view 320x240".to_string(), goal_view(&s, (320, 240)))]);
        for (label, v) in views {
            let link = |l: &str| s.world.frame_pose(&s.model, l);
            let object = |id: &str| s.world.object_pose(id);
            let mut colour = || {
                renderer
                    .render_colour(&s.scene, &link, &object, &v, &s.scenario.lights)
                    .expect("renders")
            };
            colour();
            let n = 30;
            let start = Instant::now();
            for _ in 0..n {
                black_box(colour());
            }
            let fps = f64::from(n) / start.elapsed().as_secs_f64();
            println!("render {name} {label}: {fps:.1} FPS colour only (the cameras' path)");
            let mut frame = || {
                render_world(&mut renderer, &s.scene, &s.world, &s.model, &s.scenario, &v)
                    .expect("renders")
            };
            frame();
            let n = 30;
            let start = Instant::now();
            for _ in 0..n {
                black_box(frame());
            }
            let fps = f64::from(n) / start.elapsed().as_secs_f64();
            println!("render {name} {label}: {fps:.1} FPS (render + read-back)");
            c.bench_function(&format!("render {name} {label}"), |b| {
                b.iter(|| black_box(frame()))
            });
        }
    }
}

fn stereo(c: &mut Criterion) {
    let mut renderer = Renderer::new().unwrap_or_else(|e| panic!("{e}"));
    let s = setup(&renderer, "kitchen");
    for size in STEREO_SIZES {
        let views = [
            view(&s, "stereo_left_optical", size),
            view(&s, "stereo_right_optical", size),
        ];
        let mut pair = || {
            views.map(|v| {
                render_world(&mut renderer, &s.scene, &s.world, &s.model, &s.scenario, &v)
                    .expect("renders")
            })
        };
        pair();
        let n = 20;
        let start = Instant::now();
        for _ in 0..n {
            black_box(pair());
        }
        let per_pair = start.elapsed().as_secs_f64() / f64::from(n);
        println!(
            "stereo kitchen {}x{}: {:.1} ms per pair (render + read-back of both)",
            size.0,
            size.1,
            per_pair * 1e3
        );
        c.bench_function(&format!("stereo pair kitchen {}x{}", size.0, size.1), |b| {
            b.iter(|| black_box(pair()))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = render, stereo
}
criterion_main!(benches);
