//! Small linear algebra for the renderer: 3-vectors, 3×3 rotations, rigid poses.

/// A 3-vector.
pub type Vec3 = [f32; 3];

/// Sum.
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Difference.
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Scalar multiple.
pub fn scale(a: Vec3, s: f32) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Dot product.
pub fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Euclidean length.
pub fn norm(a: Vec3) -> f32 {
    dot(a, a).sqrt()
}

/// Unit vector in the direction of `a` (`a` itself when it is zero).
pub fn normalize(a: Vec3) -> Vec3 {
    let n = norm(a);
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        a
    }
}

/// A row-major 3×3 matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mat3(pub [[f32; 3]; 3]);

impl Mat3 {
    /// The identity.
    pub const IDENTITY: Mat3 = Mat3([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    /// Rotation by `angle` radians about the unit `axis` (Rodrigues).
    pub fn rotation(axis: Vec3, angle: f32) -> Mat3 {
        let [x, y, z] = normalize(axis);
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        Mat3([
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ])
    }

    /// Rotation from yaw (about y), then pitch (about x), then roll (about z), radians.
    pub fn from_yaw_pitch_roll(yaw: f32, pitch: f32, roll: f32) -> Mat3 {
        Mat3::rotation([0.0, 0.0, 1.0], roll)
            .mul(&Mat3::rotation([1.0, 0.0, 0.0], pitch))
            .mul(&Mat3::rotation([0.0, 1.0, 0.0], yaw))
    }

    /// Matrix product `self · o`.
    pub fn mul(&self, o: &Mat3) -> Mat3 {
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| self.0[i][k] * o.0[k][j]).sum();
            }
        }
        Mat3(r)
    }

    /// Matrix–vector product.
    pub fn apply(&self, v: Vec3) -> Vec3 {
        let m = &self.0;
        [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
    }
}

/// A rigid transform `x ↦ R x + t` from object to camera coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation.
    pub r: Mat3,
    /// Translation.
    pub t: Vec3,
}

impl Pose {
    /// Applies the pose to a point.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        add(self.r.apply(p), self.t)
    }
}

/// Pinhole camera: pixel `i` covers `[i, i+1)`, so the centre of pixel (0, 0) is (0.5, 0.5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
}

impl Camera {
    /// A centred camera with horizontal field of view `fov_deg`.
    pub fn with_fov(width: u32, height: u32, fov_deg: f32) -> Camera {
        let fx = (width as f32 / 2.0) / (fov_deg.to_radians() / 2.0).tan();
        Camera { fx, fy: fx, cx: width as f32 / 2.0, cy: height as f32 / 2.0, width, height }
    }

    /// Projects a camera-space point to continuous pixel coordinates.
    pub fn project(&self, p: Vec3) -> [f32; 2] {
        [self.fx * p[0] / p[2] + self.cx, self.fy * p[1] / p[2] + self.cy]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_are_orthonormal_and_compose() {
        let r = Mat3::from_yaw_pitch_roll(0.3, -0.7, 1.1);
        let v = [0.2, -1.0, 0.5];
        assert!((norm(r.apply(v)) - norm(v)).abs() < 1e-5);
        let q = Mat3::rotation([0.0, 0.0, 1.0], std::f32::consts::FRAC_PI_2);
        let x = q.apply([1.0, 0.0, 0.0]);
        assert!((x[1] - 1.0).abs() < 1e-6 && x[0].abs() < 1e-6);
    }

    #[test]
    fn projection_puts_the_axis_at_the_principal_point() {
        let c = Camera::with_fov(320, 240, 60.0);
        assert_eq!(c.project([0.0, 0.0, 2.0]), [160.0, 120.0]);
    }
}
