//! A run's results survive its log: when the log cannot be finished, the session still hands
//! back every finished episode, and the error names the path and the operating system's error.

use rfx_core::LogProblem;
use rfx_core::explore::Event;
use rfx_lab::output::OutputFile;
use rfx_lab::{Error, LogTarget, Testbed};
use rfx_sim::EnvKind;

use crate::common::{log_dir, tiny};

#[test]
fn a_log_whose_directory_vanishes_keeps_the_results() {
    let d = log_dir("vanish");
    let logs = d.join("logs");
    let path = logs.join("run.mcap");
    let out = OutputFile::new("--out", &d.join("metrics.csv")).unwrap();
    let testbed = Testbed::builtin(EnvKind::Pendulum, 4).unwrap();
    let outcome = rfx_lab::run_testbed(testbed, tiny(3), Some(&LogTarget::file(&path)), |event| {
        if let Event::Episode(m) = event
            && m.episode == 0
        {
            std::fs::remove_dir_all(&logs).unwrap();
        }
        Ok(())
    });
    let Err(Error::Stopped {
        error,
        log_error,
        result,
    }) = outcome
    else {
        panic!("the log cannot be published into a removed directory");
    };
    assert!(log_error.is_none(), "the run itself finished");
    let message = error.to_string();
    let Error::Core(rfx_core::Error::Log { problem, .. }) = *error else {
        panic!("{message}");
    };
    assert_eq!(problem, LogProblem::Write);
    assert!(message.contains(&path.display().to_string()), "{message}");
    assert!(message.contains("No such file or directory"), "{message}");
    // Every episode is there to be written elsewhere.
    assert_eq!(result.episodes.len(), 3);
    assert_eq!(result.log, None);
    rfx_lab::report::write(&out, std::slice::from_ref(&result)).unwrap();
    let csv = std::fs::read_to_string(out.path()).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 2, "{csv}"); // 2 evaluation sets per episode
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_run_stopped_by_its_caller_returns_its_finished_episodes() {
    let d = log_dir("stopped");
    let path = d.join("run.mcap");
    let testbed = Testbed::builtin(EnvKind::Pendulum, 4).unwrap();
    let outcome =
        rfx_lab::run_testbed(
            testbed,
            tiny(4),
            Some(&LogTarget::file(&path)),
            |event| match event {
                Event::Episode(m) if m.episode == 1 => Err(rfx_core::Error::Interrupted {
                    reason: "test".into(),
                }),
                _ => Ok(()),
            },
        );
    let Err(e @ Error::Stopped { .. }) = outcome else {
        panic!("stopped");
    };
    assert!(matches!(
        e.cause(),
        Error::Core(rfx_core::Error::Interrupted { .. })
    ));
    let Error::Stopped { result, .. } = e else {
        unreachable!()
    };
    assert_eq!(result.episodes.len(), 2);
    assert_eq!(result.log.as_deref(), Some(path.as_path()));
    let log = rfx_core::record::RunLog::open(&path).unwrap();
    assert_eq!(log.episodes, result.episodes);
    std::fs::remove_dir_all(&d).ok();
}
