//! One picture of a scene and task: what the camera sees, what perception computes, and where
//! the object must go.
//!
//! ```text
//! +-----------+-----------+--------------+
//! | RGB       | depth     | segmentation |   240 px
//! +-----------+-----------+--------------+
//! | heightmap | target    | shelf with   |   256 px
//! | (2x)      | mask      | placement    |
//! +-----------+-----------+--------------+
//! ```
//! With an executed episode a third row follows (see [`EpisodeDrawing`]).
//! Depth is grey from 0.30 m (white) to 0.72 m (dark); segments get fixed colours with the
//! target outlined in white; heights run blue (table) to red (0.30 m), unobserved cells black;
//! the placement target is drawn in magenta among the shelf's objects.

use std::path::Path;

use vision::{HeightmapGrid, heightmap_from_depth};

use crate::{Conditions, Scene};
use world::layout::{environment, pile_camera, shelf_camera};
use world::render::{
    SEGMENT_BACKGROUND, SEGMENT_PREVIEW, SEGMENT_SHELF_OBJECT, SceneRenderer, segment_of_pile_object,
};
use world::seed::splitmix64;
use world::{Catalogue, WorldError};

const TILE_W: usize = 320;
const TOP_H: usize = 240;
const BOTTOM_H: usize = 256;
const PREVIEW_COLOUR: [u8; 3] = [230, 40, 220];

/// An 8-bit RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major RGB bytes.
    pub rgb: Vec<u8>,
}

impl Image {
    fn new(width: usize, height: usize) -> Self {
        Self::filled(width, height, [24; 3])
    }

    fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        let i = 3 * (y * self.width + x);
        self.rgb[i..i + 3].copy_from_slice(&c);
    }

    /// Copies a `w x h` RGB tile to `(x0, y0)`.
    fn blit(&mut self, x0: usize, y0: usize, w: usize, h: usize, tile: impl Fn(usize, usize) -> [u8; 3]) {
        for y in 0..h {
            for x in 0..w {
                self.put(x0 + x, y0 + y, tile(x, y));
            }
        }
    }

    /// A `width x height` image of one colour.
    pub fn filled(width: usize, height: usize, c: [u8; 3]) -> Self {
        Self { width, height, rgb: c.repeat(width * height) }
    }

    /// PNG bytes (deterministic: same image, same bytes).
    pub fn encode_png(&self) -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut writer = enc.write_header().map_err(|e| e.to_string())?;
            writer.write_image_data(&self.rgb).map_err(|e| e.to_string())?;
        }
        Ok(out)
    }

    /// Writes the image as PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), WorldError> {
        let err = |message: String| WorldError::Image { path: path.to_path_buf(), message };
        let bytes = self.encode_png().map_err(err)?;
        std::fs::write(path, bytes).map_err(|e| err(e.to_string()))
    }
}

fn segment_colour(segment: u16) -> [u8; 3] {
    match segment {
        SEGMENT_BACKGROUND => [40, 40, 40],
        SEGMENT_SHELF_OBJECT => [90, 90, 90],
        SEGMENT_PREVIEW => PREVIEW_COLOUR,
        s => {
            let h = splitmix64(s as u64).to_le_bytes();
            [h[0] / 2 + 100, h[1] / 2 + 100, h[2] / 2 + 100]
        }
    }
}

fn height_colour(h: f32) -> [u8; 3] {
    if h.is_nan() {
        return [0, 0, 0];
    }
    const STOPS: [(f32, [f32; 3]); 4] = [
        (0.0, [30.0, 30.0, 90.0]),
        (0.33, [30.0, 140.0, 200.0]),
        (0.66, [240.0, 220.0, 60.0]),
        (1.0, [220.0, 40.0, 30.0]),
    ];
    let t = (h / 0.30).clamp(0.0, 1.0);
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(STOPS.len() - 1).max(1);
    let (t0, c0) = STOPS[k - 1];
    let (t1, c1) = STOPS[k];
    let a = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    [0, 1, 2].map(|i| (c0[i] + a * (c1[i] - c0[i])).round() as u8)
}

/// What an executed episode did, for the panel's third row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeDrawing {
    /// The reorientation pose the object was put down at (none for a direct pick-and-place).
    pub reorientation: Option<math::Pose>,
    /// Where it settled after the release.
    pub settled: Option<math::Pose>,
    /// Where it ended.
    pub final_pose: Option<math::Pose>,
    /// Whether the episode succeeded.
    pub success: bool,
}

const PICK_COLOUR: [u8; 3] = [250, 210, 40];
const SETTLED_COLOUR: [u8; 3] = [40, 200, 230];

/// Draws the panel for task `task_index` of `scene`; with `episode`, a third row shows the
/// executed episode: the target where it was picked (yellow), the reorientation pose (magenta)
/// and where it settled (cyan) on the table; the final pose on the shelf with the target's
/// outline in magenta; and a green (success) or red (failure) tile. The camera's tiles are its
/// first frame of the episode in the world `conditions` describe.
pub fn render_panel(
    catalogue: &Catalogue,
    scene: &Scene,
    (task_index, conditions): (usize, &Conditions),
    episode: Option<&EpisodeDrawing>,
) -> Result<Image, WorldError> {
    // The scene as the episode finds it, throughout the panel.
    let scene = &conditions.at_rest(scene);
    let task = scene.task(task_index)?;
    let camera = pile_camera();
    let frame = conditions.camera_frame(catalogue, scene);
    let heightmap = heightmap_from_depth(&frame.depth, &camera, &HeightmapGrid::pile())?;
    let target = segment_of_pile_object(task.target_index);
    let rows = if episode.is_some() { TOP_H + BOTTOM_H + TOP_H } else { TOP_H + BOTTOM_H };
    let mut img = Image::new(3 * TILE_W, rows);
    let px = |x: usize, y: usize| y * TILE_W + x;

    img.blit(0, 0, TILE_W, TOP_H, |x, y| {
        let i = 3 * px(x, y);
        [frame.rgb[i], frame.rgb[i + 1], frame.rgb[i + 2]]
    });
    img.blit(TILE_W, 0, TILE_W, TOP_H, |x, y| {
        let d = frame.depth[px(x, y)];
        let g = if d > 0.0 { (255.0 - (d - 0.30) / 0.42 * 225.0).clamp(30.0, 255.0) as u8 } else { 0 };
        [g, g, g]
    });
    let seg = &frame.segmentation;
    img.blit(2 * TILE_W, 0, TILE_W, TOP_H, |x, y| {
        let s = seg[px(x, y)];
        let edge = s == target
            && [(1i32, 0i32), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| {
                let (nx, ny) = (x as i32 + dx, y as i32 + dy);
                nx < 0
                    || ny < 0
                    || nx >= TILE_W as i32
                    || ny >= TOP_H as i32
                    || seg[px(nx as usize, ny as usize)] != target
            });
        if edge { [255, 255, 255] } else { segment_colour(s) }
    });

    let grid = heightmap.grid;
    let (hx0, hy0) = ((TILE_W - 2 * grid.cols) / 2, TOP_H);
    img.blit(hx0, hy0, 2 * grid.cols, 2 * grid.rows, |x, y| height_colour(heightmap.at(y / 2, x / 2)));

    // Target mask: the target in colour, everything else dimmed.
    img.blit(TILE_W, TOP_H + (BOTTOM_H - TOP_H) / 2, TILE_W, TOP_H, |x, y| {
        let i = 3 * px(x, y);
        let c = [frame.rgb[i], frame.rgb[i + 1], frame.rgb[i + 2]];
        if seg[px(x, y)] == target { c } else { c.map(|v| v / 5) }
    });

    let mut shelf_view = SceneRenderer::new();
    shelf_view.add_static(&environment());
    for o in &scene.shelf_objects {
        shelf_view.add_object(catalogue.model(o.class), o.pose, SEGMENT_SHELF_OBJECT, None);
    }
    shelf_view.add_object(
        catalogue.model(task.target_class),
        task.placement,
        SEGMENT_PREVIEW,
        Some(PREVIEW_COLOUR),
    );
    let shelf_frame = shelf_view.render(&shelf_camera());
    img.blit(2 * TILE_W, TOP_H + (BOTTOM_H - TOP_H) / 2, TILE_W, TOP_H, |x, y| {
        let i = 3 * px(x, y);
        [shelf_frame.rgb[i], shelf_frame.rgb[i + 1], shelf_frame.rgb[i + 2]]
    });
    if let Some(ep) = episode {
        draw_episode(&mut img, catalogue, scene, task, ep);
    }
    Ok(img)
}

fn draw_episode(
    img: &mut Image,
    catalogue: &Catalogue,
    scene: &Scene,
    task: &crate::Task,
    ep: &EpisodeDrawing,
) {
    let y0 = TOP_H + BOTTOM_H;
    let px = |x: usize, y: usize| y * TILE_W + x;
    let model = catalogue.model(task.target_class);

    let mut table = SceneRenderer::new();
    table.add_static(&environment());
    for (i, o) in scene.objects.iter().enumerate() {
        let tint = (i == task.target_index).then_some(PICK_COLOUR);
        table.add_object(catalogue.model(o.class), o.pose, segment_of_pile_object(i), tint);
    }
    for (pose, colour) in [(ep.reorientation, PREVIEW_COLOUR), (ep.settled, SETTLED_COLOUR)] {
        if let Some(p) = pose {
            table.add_object(model, p, SEGMENT_PREVIEW, Some(colour));
        }
    }
    // The pile camera raised to take in the reorientation area too.
    let camera = vision::CameraModel::looking_down(
        vision::Intrinsics::from_fovy(TILE_W as u32, TOP_H as u32, 55f32.to_radians()),
        math::Vector::new(0.5, -0.2, 0.85),
    );
    let f = table.render(&camera);
    img.blit(0, y0, TILE_W, TOP_H, |x, y| {
        let i = 3 * px(x, y);
        [f.rgb[i], f.rgb[i + 1], f.rgb[i + 2]]
    });

    let mut shelf = SceneRenderer::new();
    shelf.add_static(&environment());
    for o in &scene.shelf_objects {
        shelf.add_object(catalogue.model(o.class), o.pose, SEGMENT_SHELF_OBJECT, None);
    }
    if let Some(p) = ep.final_pose {
        shelf.add_object(model, p, SEGMENT_PREVIEW, None);
    }
    let cam = shelf_camera();
    let f = shelf.render(&cam);
    let mut ghost = SceneRenderer::new();
    ghost.add_object(model, task.placement, SEGMENT_PREVIEW, None);
    let outline = ghost.render(&cam).segmentation;
    img.blit(TILE_W, y0, TILE_W, TOP_H, |x, y| {
        let inside = |x: i32, y: i32| {
            x >= 0
                && y >= 0
                && x < TILE_W as i32
                && y < TOP_H as i32
                && outline[px(x as usize, y as usize)] == SEGMENT_PREVIEW
        };
        let (xi, yi) = (x as i32, y as i32);
        if inside(xi, yi)
            && [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| !inside(xi + dx, yi + dy))
        {
            return PREVIEW_COLOUR;
        }
        let i = 3 * px(x, y);
        [f.rgb[i], f.rgb[i + 1], f.rgb[i + 2]]
    });
    let verdict = if ep.success { [40, 170, 70] } else { [190, 50, 40] };
    img.blit(2 * TILE_W, y0, TILE_W, TOP_H, |_, _| verdict);
}
