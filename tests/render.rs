use homography_servo::camera::Intrinsics;
use homography_servo::na::{Point3, Vector3};
use homography_servo::render::{look_at, save_png, RenderConfig, Renderer};
use homography_servo::target::Target;

#[test]
fn smoke() {
    let mut r = Renderer::new(&RenderConfig::default()).unwrap();
    println!("{}", r.adapter_info());
    let t = Target::default();
    r.set_target(&t).unwrap();
    let intr = Intrinsics::centered(800.0, 640, 480);
    let pose = look_at(Point3::new(0.1, 0.05, 0.5), Point3::origin(), Vector3::y()).unwrap();
    let img = r.render_camera(&intr, &pose).unwrap();
    save_png(&img, "/tmp/render_smoke.png").unwrap();
    let t0 = std::time::Instant::now();
    for _ in 0..20 {
        r.render_camera(&intr, &pose).unwrap();
    }
    println!("{:?} per frame", t0.elapsed() / 20);
    for (i, c) in t.dot_centers_world().iter().enumerate() {
        println!("{i} {:?}", intr.project_world(&pose, c));
    }
}
