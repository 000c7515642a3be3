//! Classical baselines the learned descriptors are compared with: dense SIFT (descriptors at
//! every pixel, fixed scale and orientation) and SIFT at its own keypoints, both through
//! OpenCV and evaluated with the same metric code as the learned descriptors.

pub mod dense_sift;
pub mod sift;
pub mod sift_keypoints;
pub mod sift_match;
