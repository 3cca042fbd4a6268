//! Tests of the recorder: a failing disk, publishing beside an existing file, unique names.

use super::*;
use crate::explore::ExplorerConfig;
use crate::model::ModelKind;
use crate::plan::IcemConfig;
use crate::{Bounds, Step, System};

struct Drift(f64);

impl System for Drift {
    fn name(&self) -> &str {
        "drift"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> Bounds {
        Bounds::symmetric_unit(1)
    }
    fn observation_bounds(&self) -> Bounds {
        Bounds::unbounded(1)
    }
    fn dt(&self) -> f64 {
        0.1
    }
    fn reset(&mut self, _: u64) -> crate::Result<Vec<f64>> {
        self.0 = 0.0;
        Ok(vec![0.0])
    }
    fn step(&mut self, a: &[f64]) -> crate::Result<Step> {
        self.0 += 0.1 * a[0].clamp(-1.0, 1.0);
        Ok(Step {
            observation: vec![self.0],
            terminated: false,
            reward: None,
        })
    }
}

fn explorer(episodes: usize) -> crate::Result<Explorer> {
    let mut config = ExplorerConfig {
        episodes,
        steps: 10,
        zero_shot_every: 0,
        ..Default::default()
    };
    config.model.kind = ModelKind::Gp;
    config.mpc.icem = IcemConfig {
        horizon: 2,
        population: 4,
        elites: 2,
        iterations: 1,
        ..Default::default()
    };
    Explorer::new(config, Box::new(Drift(0.0)), vec![], vec![])
}

/// A disk with `room` bytes free (shared, so that a test can fill it mid-run).
struct Full {
    at: usize,
    end: usize,
    room: Arc<std::sync::atomic::AtomicUsize>,
}

impl Write for Full {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let room = self.room.load(std::sync::atomic::Ordering::Relaxed);
        if self.at + buf.len() > self.end.max(room) {
            return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
        }
        self.at += buf.len();
        self.end = self.end.max(self.at);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Full {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        let at = match pos {
            std::io::SeekFrom::Start(p) => p as i64,
            std::io::SeekFrom::End(d) => self.end as i64 + d,
            std::io::SeekFrom::Current(d) => self.at as i64 + d,
        };
        self.at = at.max(0) as usize;
        Ok(self.at as u64)
    }
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rfx-record-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::create_dir_all(&dir);
    dir
}

#[test]
fn a_full_disk_reports_the_os_error_and_stops_writing() -> crate::Result<()> {
    let mut explorer = explorer(3)?;
    let first_error = Arc::new(OnceLock::new());
    let room = Arc::new(std::sync::atomic::AtomicUsize::new(usize::MAX));
    let disk = Disk {
        inner: Full {
            at: 0,
            end: 0,
            room: room.clone(),
        },
        first_error: first_error.clone(),
    };
    let dir = temp("full");
    let path = dir.join("run.mcap");
    let mut recorder = Recorder::start_on(
        &path,
        part_path(&path),
        Box::new(BufWriter::new(disk)),
        first_error,
        explorer_header(&explorer)?,
    )?;
    let mut errors = Vec::new();
    let outcome = explorer.run(|event| {
        let logged = recorder.record(&event);
        if let Event::Episode(_) = event {
            // The disk fills up after the first episode.
            room.store(0, std::sync::atomic::Ordering::Relaxed);
        }
        logged.inspect_err(|e| errors.push(e.to_string()))
    });
    let Err(stopped) = outcome else {
        panic!("the run should stop on the full disk");
    };
    let finished = recorder.finish(Some(&stopped));
    let Err(finish_error) = finished else {
        panic!("finishing on a full disk cannot succeed");
    };
    for message in errors.iter().chain([&finish_error.to_string()]) {
        assert!(message.contains("No space left on device"), "{message}");
        assert!(!message.contains("attempted another write"), "{message}");
    }
    assert!(!path.exists(), "nothing is published from a failed disk");
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn finishing_never_replaces_a_file_that_appeared_meanwhile() -> crate::Result<()> {
    let dir = temp("publish");
    let path = dir.join("run.mcap");
    let mut explorer = explorer(1)?;
    let mut recorder = Recorder::create(&path, &explorer)?;
    explorer.run(|event| recorder.record(&event))?;
    std::fs::write(&path, b"the user's own file")
        .map_err(|e| log_error(&path, LogProblem::Write, e))?;
    let published = recorder.finish(None)?;
    assert_eq!(published, dir.join("run-1.mcap"));
    let kept = std::fs::read(&path).map_err(|e| log_error(&path, LogProblem::Read, e))?;
    assert_eq!(kept, b"the user's own file");
    assert!(!part_path(&path).exists());
    assert_eq!(RunLog::open(&published)?.episodes.len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn unique_names_are_reserved_atomically() -> crate::Result<()> {
    let dir = temp("unique");
    let path = dir.join("run.mcap");
    let explorer = explorer(1)?;
    // Reserved but not finished: each takes the next free name, as a parallel run would.
    let recorders: Vec<Recorder> = (0..4)
        .map(|_| Recorder::create_unique(&path, &explorer))
        .collect::<crate::Result<_>>()?;
    let names: Vec<&Path> = recorders.iter().map(Recorder::path).collect();
    assert_eq!(
        names,
        ["run.mcap", "run-1.mcap", "run-2.mcap", "run-3.mcap"].map(|n| dir.join(n))
    );
    let Err(taken) = Recorder::create(&path, &explorer) else {
        panic!("an exact name whose .part exists is taken");
    };
    assert!(taken.to_string().contains("another run"), "{taken}");
    let Err(directory) = Recorder::create(&dir, &explorer) else {
        panic!("a directory is not a log file");
    };
    assert!(
        directory.to_string().contains("is a directory"),
        "{directory}"
    );
    for r in recorders {
        r.finish(None)?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
