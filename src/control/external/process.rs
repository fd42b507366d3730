//! The process of an external controller: started in its own process group, its stdout
//! read line by line on a thread (a line longer than [`super::MAX_ANSWER_BYTES`] ends
//! the reading), its stderr passed through to gradbed's and its last lines kept;
//! stopped by closing its stdin, killed if it does not exit, and always reaped.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::MAX_ANSWER_BYTES;

/// Lines of the process's stderr kept for the message when it exits.
const STDERR_LINES_KEPT: usize = 5;
/// How long a stopped process's stderr reader is given to pass on its last lines (a
/// grandchild holding the pipe open must not hold the run up).
const STDERR_DRAIN_WAIT: Duration = Duration::from_millis(200);

/// A line read from the process's stdout.
pub(super) enum Line {
    Text(String),
    TooLong,
}

/// The running process and the threads that read its outputs.
pub(super) struct Process {
    child: Child,
    stdin: Option<BufWriter<ChildStdin>>,
    pub(super) lines: Receiver<Line>,
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    stderr_done: Receiver<()>,
}

impl Process {
    pub(super) fn spawn(argv: &[String]) -> std::io::Result<Self> {
        let mut command = Command::new(&argv[0]);
        command
            .args(&argv[1..])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        // Its own process group: a Ctrl-C at the terminal stops gradbed's run (which
        // then ends the process), not the process under it.
        #[cfg(unix)]
        std::os::unix::process::CommandExt::process_group(&mut command, 0);
        let mut child = command.spawn()?;
        let stdin = child.stdin.take().map(BufWriter::new);
        let stdout = child.stdout.take().expect("stdout is piped");
        let stderr = child.stderr.take().expect("stderr is piped");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            let mut buf = Vec::new();
            loop {
                buf.clear();
                match reader
                    .by_ref()
                    .take(MAX_ANSWER_BYTES as u64 + 1)
                    .read_until(b'\n', &mut buf)
                {
                    Ok(0) | Err(_) => return,
                    Ok(_) if buf.len() > MAX_ANSWER_BYTES => {
                        let _ = tx.send(Line::TooLong);
                        return;
                    }
                    Ok(_) => {
                        let text = String::from_utf8_lossy(&buf).trim_end_matches(['\n', '\r']).to_owned();
                        if tx.send(Line::Text(text)).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        let stderr_tail = Arc::new(Mutex::new(VecDeque::new()));
        let tail = stderr_tail.clone();
        let (done_tx, stderr_done) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stderr);
            let mut buf = Vec::new();
            while let Ok(n) = reader.read_until(b'\n', &mut buf) {
                if n == 0 {
                    break;
                }
                let line = String::from_utf8_lossy(&buf).trim_end_matches(['\n', '\r']).to_owned();
                eprintln!("{line}");
                if let Ok(mut t) = tail.lock() {
                    if t.len() == STDERR_LINES_KEPT {
                        t.pop_front();
                    }
                    t.push_back(line);
                }
                buf.clear();
            }
            let _ = done_tx.send(());
        });
        Ok(Self {
            child,
            stdin,
            lines,
            stderr_tail,
            stderr_done,
        })
    }

    /// Writes `line` and a newline, and flushes.
    pub(super) fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::BrokenPipe, "stdin closed"))?;
        stdin.write_all(line)?;
        stdin.write_all(b"\n")?;
        stdin.flush()
    }

    /// Closes stdin, gives the process `grace` to exit, kills it if it has not, and
    /// waits for it (reaps it). Its exit status, if it could be read.
    pub(super) fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(mut stdin) = self.stdin.take() {
            let _ = stdin.flush();
        }
        let mut status = self.exited(grace);
        if status.is_none() {
            let _ = self.child.kill();
            status = self.child.wait().ok();
        }
        // Let the stderr thread pass on the last lines (it ends at the pipe's end; a
        // grandchild holding the pipe open must not hold the run up).
        let _ = self.stderr_done.recv_timeout(STDERR_DRAIN_WAIT);
        status
    }

    /// The exit status if the process has exited, waiting up to `wait` for it.
    pub(super) fn exited(&mut self, wait: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + wait;
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) => return Some(s),
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(1)),
                _ => return None,
            }
        }
    }

    pub(super) fn stderr_tail(&self) -> String {
        let tail = self.stderr_tail.lock().map(|t| t.iter().cloned().collect::<Vec<_>>());
        match tail {
            Ok(lines) if !lines.is_empty() => format!("; its last stderr lines: {}", lines.join(" | ")),
            _ => String::new(),
        }
    }
}
