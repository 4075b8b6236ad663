//! What can go wrong estimating a pose.

/// Why [`crate::Estimator::estimate`] gave no pose.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum PoseError {
    /// A buffer does not hold what the camera's image size calls for.
    #[error("{buffer} buffer has {got} elements, the camera's {width} x {height} image needs {expected}")]
    BufferSize {
        /// Which buffer: `"rgb"`, `"depth"` or `"mask"`.
        buffer: &'static str,
        /// Elements in the buffer.
        got: usize,
        /// Elements the camera calls for (3 per pixel for RGB).
        expected: usize,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// No pixel of the mask is set.
    #[error("the target mask is empty (0 of {pixels} pixels set)")]
    EmptyMask {
        /// Pixels in the image.
        pixels: usize,
    },
    /// Too few masked pixels have a depth reading to fit a pose to.
    #[error(
        "only {valid} of the {masked} masked pixels have a depth reading; at least {required} are needed"
    )]
    TooFewPoints {
        /// Masked pixels with a finite, positive depth.
        valid: usize,
        /// Masked pixels.
        masked: usize,
        /// The minimum the estimator asks for.
        required: usize,
    },
    /// Every hypothesis ended below the table or without correspondences.
    #[error("none of the {hypotheses} pose hypotheses converged to a pose resting above the table")]
    NoHypothesisConverged {
        /// Hypotheses refined.
        hypotheses: usize,
    },
}
