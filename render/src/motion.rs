//! Smooth random 6-DoF trajectories and light paths, seeded.
//!
//! Every degree of freedom is a sum of sinusoids with random frequencies and phases
//! (smooth, bounded), plus a steady turn about the vertical axis so that the object shows
//! all of its sides over a video.

use serde::{Deserialize, Serialize};

use descry_graph::seed::mix;

use super::math::{normalize, Camera, Mat3, Pose, Vec3};

/// How the object moves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionParams {
    /// Mean rotation speed in degrees per frame.
    pub rotation_speed: f32,
    /// Amplitude of the side-to-side translation, as a fraction of the free room in view.
    pub translation_range: f32,
    /// Amplitude of the motion in depth, as a fraction of the object distance.
    pub depth_range: f32,
    /// Object size on screen: its bounding sphere spans this fraction of the image height.
    pub scale: f32,
}

impl Default for MotionParams {
    fn default() -> Self {
        MotionParams { rotation_speed: 3.0, translation_range: 0.4, depth_range: 0.1, scale: 0.75 }
    }
}

/// Half a turn about x: object +y (up) becomes camera −y (up in the image).
const UPRIGHT: Mat3 = Mat3([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);

/// A smooth random function of time: `Σ a_k sin(ω_k t + φ_k)`, values in about [-1, 1].
#[derive(Clone, Debug)]
struct Wave {
    terms: Vec<(f32, f32, f32)>,
}

impl Wave {
    fn new(seed: u64, base_freq: f32) -> Wave {
        let unit = |k: u64| (mix(seed ^ k) >> 40) as f32 / (1u64 << 24) as f32;
        let terms = (0..3)
            .map(|k| {
                let amp = [0.6, 0.3, 0.1][k as usize];
                let freq = base_freq * (0.6 + 0.8 * unit(3 * k + 1)) * (k as f32 + 1.0);
                let phase = unit(3 * k + 2) * std::f32::consts::TAU;
                (amp, freq, phase)
            })
            .collect();
        Wave { terms }
    }

    fn at(&self, t: f32) -> f32 {
        self.terms.iter().map(|(a, w, p)| a * (w * t + p).sin()).sum()
    }
}

/// The object's pose for every frame: camera looks down +z, object at distance so that
/// it spans `scale` of the image height, moving within the view.
pub fn trajectory(frames: usize, camera: &Camera, p: &MotionParams, seed: u64) -> Vec<Pose> {
    let distance = camera.fy / (p.scale.max(0.05) * camera.height as f32 / 2.0);
    let speed = p.rotation_speed.to_radians();
    let waves: Vec<Wave> = (0..6).map(|k| Wave::new(mix(seed.wrapping_add(k)), 0.05)).collect();
    let direction = if mix(seed ^ 0xD1) & 1 == 0 { 1.0 } else { -1.0 };
    // Free room for the centre so that the bounding sphere stays mostly in view.
    let room_x = (distance * camera.cx / camera.fx - 0.8).max(0.0);
    let room_y = (distance * camera.cy / camera.fy - 0.8).max(0.0);
    (0..frames)
        .map(|i| {
            let t = i as f32;
            let yaw = direction * speed * t + 0.6 * waves[0].at(t);
            let pitch = 0.35 * waves[1].at(t) + 0.15;
            let roll = 0.25 * waves[2].at(t);
            // Objects are modelled y-up; the camera's y points down the image.
            let r = Mat3::from_yaw_pitch_roll(yaw, pitch, roll).mul(&UPRIGHT);
            let tr: Vec3 = [
                p.translation_range * room_x * waves[3].at(t),
                p.translation_range * room_y * waves[4].at(t),
                distance * (1.0 + p.depth_range * waves[5].at(t)),
            ];
            Pose { r, t: tr }
        })
        .collect()
}

/// A light for one frame: unit direction towards the light (camera coordinates) and intensity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Unit vector from the surface towards the light.
    pub direction: Vec3,
    /// Multiplier of the diffuse term.
    pub intensity: f32,
}

/// Lights for every frame; `variation` 0 keeps the light fixed, 1 swings direction and
/// intensity noticeably over the video.
pub fn lights(frames: usize, variation: f32, seed: u64) -> Vec<Light> {
    let a = Wave::new(mix(seed ^ 0x11), 0.03);
    let b = Wave::new(mix(seed ^ 0x22), 0.04);
    let c = Wave::new(mix(seed ^ 0x33), 0.05);
    (0..frames)
        .map(|i| {
            let t = i as f32;
            let az = 0.5 + variation * 0.9 * a.at(t);
            let el = -0.5 + variation * 0.35 * b.at(t);
            let direction = normalize([az.sin() * el.cos(), el.sin(), -az.cos() * el.cos()]);
            Light { direction, intensity: 1.0 + variation * 0.35 * c.at(t) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_are_smooth_seeded_and_in_view() {
        let cam = Camera::with_fov(320, 240, 50.0);
        let p = MotionParams::default();
        let a = trajectory(100, &cam, &p, 5);
        assert_eq!(a, trajectory(100, &cam, &p, 5));
        assert_ne!(a, trajectory(100, &cam, &p, 6));
        for w in a.windows(2) {
            let d = super::super::math::norm(super::super::math::sub(w[1].t, w[0].t));
            assert!(d < 0.2, "translation step {d}");
        }
        for pose in &a {
            let [u, v] = cam.project(pose.t);
            assert!((0.0..320.0).contains(&u) && (0.0..240.0).contains(&v), "centre leaves the view: {u} {v}");
        }
    }

    #[test]
    fn zero_variation_keeps_the_light_fixed() {
        let l = lights(10, 0.0, 3);
        assert!(l.windows(2).all(|w| w[0] == w[1]));
        let l = lights(50, 1.0, 3);
        assert!(l.windows(2).any(|w| w[0] != w[1]));
    }
}
