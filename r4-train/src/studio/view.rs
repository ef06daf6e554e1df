//! How the page shows the trajectories (channel names, the drawn arm,
//! frames, videos), and the data a studio starts from.

use std::path::Path;

use super::{Studio, StudioError};
use crate::data::{DataError, Dataset, LoadOptions};

/// How the page shows a trajectory.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct View {
    obs_names: Vec<String>,
    act_names: Vec<String>,
    /// The observations follow Reacher's layout: draw the arm.
    arm: bool,
    frames: bool,
    videos: bool,
}

/// The data file, its frames and the loader's warnings.
pub(super) fn load_data(
    path: &Path,
    load: &LoadOptions,
) -> Result<(Dataset, Option<crate::data::Frames>, Vec<String>), StudioError> {
    let (data, warnings) = Dataset::load_with_warnings(path, load)?;
    if data.is_empty() {
        return Err(StudioError::Data(DataError::new(
            path,
            "holds no trajectories",
        )));
    }
    let frames = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"))
    {
        crate::data::read_frames(path, load.max_input_bytes)?
    } else {
        None
    };
    if let Some(f) = &frames
        && (f.n != data.len() || f.horizon < data.horizon)
    {
        return Err(StudioError::Data(DataError::new(
            path,
            format!(
                "frames has {} trajectories of {} frames, but the data has {} of up to {} steps",
                f.n,
                f.horizon,
                data.len(),
                data.horizon
            ),
        )));
    }
    Ok((data, frames, warnings))
}

/// No trajectories and no sizes yet: a live studio before its first batch.
pub(super) fn empty_data() -> Dataset {
    Dataset {
        obs_dim: 0,
        act_dim: 0,
        obs: Vec::new(),
        act: Vec::new(),
        offsets: vec![0],
        ratings: Vec::new(),
        num_classes: 1,
        true_return: None,
        horizon: 0,
        layout: None,
    }
}

fn is_reacher_layout(ds: &Dataset) -> bool {
    if ds.obs_dim != 10 || ds.act_dim != 2 || ds.total_steps() == 0 {
        return false;
    }
    let steps = ds.total_steps();
    let stride = (steps / 64).max(1);
    (0..steps).step_by(stride).all(|t| {
        let o = &ds.obs[t * 10..t * 10 + 10];
        (o[0] * o[0] + o[2] * o[2] - 1.0).abs() < 1e-3
            && (o[1] * o[1] + o[3] * o[3] - 1.0).abs() < 1e-3
    })
}

impl Studio {
    /// How the page shows the trajectories as they stand.
    pub(crate) fn view(&self) -> View {
        let pool = self.pool();
        let data = &pool.data;
        let arm = is_reacher_layout(data);
        const REACHER: [&str; 10] = [
            "cos θ1",
            "cos θ2",
            "sin θ1",
            "sin θ2",
            "target x",
            "target y",
            "θ̇1",
            "θ̇2",
            "tip − target x",
            "tip − target y",
        ];
        View {
            obs_names: (0..data.obs_dim)
                .map(|k| {
                    if arm {
                        REACHER[k].to_string()
                    } else {
                        format!("obs {k}")
                    }
                })
                .collect(),
            act_names: (0..data.act_dim).map(|k| format!("act {k}")).collect(),
            arm,
            frames: pool.has_frames(),
            videos: self.cfg.videos.is_some(),
        }
    }
}
