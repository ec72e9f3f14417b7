//! `armctl top`: a live terminal view of an instance (or a recording played back): tracking
//! error and torque charts, estimates against truth, loop timing, safety and events, the plant's
//! announcement.
//!
//! Three parts kept apart: [`model`] (what the screen shows, fed by wire messages), the sources
//! ([`live`] over a message source, local or remote; [`player`] for a file) and [`view`] (drawing). The loop reads the
//! source at most every [`READ_EVERY`] and redraws at most every `--redraw-ms` (100 ms default).

pub mod live;
pub mod model;
pub mod player;
pub mod view;

use model::{Model, Names};
use ratatui::backend::{Backend, TestBackend};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::Terminal;
use recording::Interest;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use transport::process::{bad_input, StopFlag, EXIT_RUNTIME};
use view::{Pane, View};

/// Subscribers (or the player) are read at most this often: 50 Hz.
pub const READ_EVERY: Duration = Duration::from_millis(20);
/// A wake-up of top's own loop later than this (past its planned sleep) is counted as a machine
/// stall: top runs at normal priority and does nothing else, so a gap this long is the machine's.
const STALL_NS: u64 = 10_000_000;

#[derive(Debug, clap::Args)]
pub struct TopArgs {
    /// A recording to play back (`armctl record`, `armctl run --record`) instead of a live
    /// instance.
    pub file: Option<PathBuf>,
    /// The instance to watch [default: "default"].
    #[arg(long, value_parser = transport::process::instance_name, conflicts_with = "file")]
    pub instance: Option<String>,
    /// Without a terminal: render this many frames as text on stdout, one per redraw, then exit.
    #[arg(long)]
    pub headless_frames: Option<u64>,
    /// Headless frame size, columns x rows.
    #[arg(long, default_value = "120x40", value_parser = size)]
    pub size: (u16, u16),
    /// Redraw at most this often, ms (at least 100: 10 Hz).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(100..=10_000))]
    pub redraw_ms: u64,
    /// Watch an instance on another host through its zenoh gateway (`armctl gateway`).
    #[command(flatten)]
    pub zenoh: remote::ZenohArgs,
    /// Playback speed of a recording (x real time on its clock).
    #[arg(long, default_value_t = 1.0, value_parser = speed)]
    pub speed: f64,
}

fn size(s: &str) -> Result<(u16, u16), String> {
    let bad = || format!("{s:?}: expected COLUMNSxROWS, e.g. 120x40, at least 60x20");
    let (w, h) = s.split_once('x').ok_or_else(bad)?;
    let (w, h): (u16, u16) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if w < 60 || h < 20 {
        return Err(bad());
    }
    Ok((w, h))
}

fn speed(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected a finite speed > 0")),
    }
}

/// A source of messages for the model.
enum Source {
    Live(Box<live::Live>),
    File { player: player::Player, name: String },
}

impl Source {
    fn read(&mut self, m: &mut Model, wall_s: f64) {
        match self {
            Source::Live(l) => l.poll(m),
            Source::File { player, .. } => player.advance(wall_s, m),
        }
    }
    fn describe(&self, m: &Model) -> String {
        match self {
            Source::Live(l) => l.describe(m),
            Source::File { player, name } => player.describe(name),
        }
    }
    fn keys(&self) -> &'static str {
        match self {
            Source::Live(_) => "q quit | Tab/1-4 panes | space pause",
            Source::File { .. } => {
                "q quit | Tab/1-4 panes | space play/pause | <- -> seek 1 s | PgUp PgDn 10 s | Home/End | + - speed"
            }
        }
    }
}

pub fn run(args: TopArgs) -> ExitCode {
    let headless = args.headless_frames;
    if headless.is_none() && !std::io::stdout().is_terminal() {
        return bad_input(
            "armctl top",
            "stdout is not a terminal; use --headless-frames N to print N frames as text",
        );
    }
    let (source, model) = match &args.file {
        Some(path) => match recording::read(path) {
            // A killed recorder's file (no footer) plays what it holds; one with nothing whole
            // in it is not a recording.
            Ok(r) if !r.complete && r.messages.is_empty() => {
                let why = r.torn.unwrap_or_else(|| "no footer".into());
                return bad_input(
                    "armctl top",
                    format!("{}: not an MCAP recording ({why})", path.display()),
                );
            }
            Ok(r) => {
                let names = Names::from_recording(&r);
                let player = player::Player::new(r.messages, args.speed);
                let name = path.display().to_string();
                (Source::File { player, name }, Model::new(names))
            }
            Err(e) => return bad_input("armctl top", format!("{}: {e:#}", path.display())),
        },
        None => {
            let instance = args.instance.clone().unwrap_or_else(|| "default".into());
            let src: Box<dyn recording::Source> = if args.zenoh.given() {
                match remote::source::RemoteSource::new(&args.zenoh, &instance, Interest::LOW_RATE) {
                    Ok(s) => Box::new(s),
                    Err(e) => {
                        eprintln!("armctl top: {e:#}");
                        return ExitCode::from(EXIT_RUNTIME);
                    }
                }
            } else {
                let role = format!("top-{}", std::process::id());
                Box::new(transport::source::Local::new(&instance, Interest::LOW_RATE).with_role(&role))
            };
            (Source::Live(Box::new(live::Live::new(src))), Model::default())
        }
    };
    let stop = match StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("armctl top: {e:#}");
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    let mut ui = Ui {
        source,
        model,
        frozen: None,
        view: View {
            pane: Pane::Overview,
            paused: false,
            source: String::new(),
            keys: "",
            stalls: None,
        },
        redraw: Duration::from_millis(args.redraw_ms),
    };
    let r = match headless {
        Some(n) => {
            let (w, h) = args.size;
            ui.headless(n, w, h, &stop)
        }
        None => ui.interactive(&stop),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("armctl top: {e:#}");
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

struct Ui {
    source: Source,
    model: Model,
    /// What a paused live view shows (the model keeps receiving underneath).
    frozen: Option<Model>,
    view: View,
    redraw: Duration,
}

/// Gaps in top's own wake-ups: count and longest, ms.
#[derive(Default)]
struct Stalls {
    n: u64,
    longest_ms: f64,
}

impl Stalls {
    fn note(&mut self, late_ns: u64) {
        if late_ns > STALL_NS {
            self.n += 1;
            self.longest_ms = self.longest_ms.max(late_ns as f64 / 1e6);
        }
    }
}

impl Ui {
    fn draw<B: Backend>(&mut self, term: &mut Terminal<B>, stalls: &Stalls) -> anyhow::Result<()>
    where
        B::Error: std::error::Error + Send + Sync + 'static,
    {
        self.view.source = self.source.describe(&self.model);
        self.view.keys = self.source.keys();
        self.view.stalls = matches!(self.source, Source::Live(_)).then_some((stalls.n, stalls.longest_ms));
        let m = self.frozen.as_ref().unwrap_or(&self.model);
        term.draw(|f| view::draw(f, m, &self.view))?;
        Ok(())
    }

    /// Frames at the redraw rate as text on stdout, separated by a line naming each.
    fn headless(&mut self, frames: u64, w: u16, h: u16, stop: &StopFlag) -> anyhow::Result<()> {
        let mut term = Terminal::new(TestBackend::new(w, h))?;
        let mut stalls = Stalls::default();
        let mut last = Instant::now();
        for k in 0..frames {
            let frame_end = last + self.redraw;
            while !stop.is_set() {
                let now = Instant::now();
                if now >= frame_end {
                    break;
                }
                let nap = READ_EVERY.min(frame_end - now);
                std::thread::sleep(nap);
                stalls.note((Instant::now() - now).saturating_sub(nap).as_nanos() as u64);
                self.source.read(&mut self.model, (Instant::now() - last).as_secs_f64());
                last = Instant::now();
            }
            if stop.is_set() {
                break;
            }
            self.draw(&mut term, &stalls)?;
            println!("--- frame {} ---", k + 1);
            print!("{}", view::to_text(term.backend().buffer()));
        }
        Ok(())
    }

    fn interactive(&mut self, stop: &StopFlag) -> anyhow::Result<()> {
        let mut term = ratatui::try_init()?;
        let r = self.interactive_loop(&mut term, stop);
        ratatui::restore();
        r
    }

    fn interactive_loop(&mut self, term: &mut ratatui::DefaultTerminal, stop: &StopFlag) -> anyhow::Result<()> {
        let mut stalls = Stalls::default();
        let mut last_read = Instant::now();
        let mut last_draw: Option<Instant> = None;
        while !stop.is_set() {
            let t0 = Instant::now();
            let mut dirty = false;
            if event::poll(READ_EVERY)? {
                match event::read()? {
                    Event::Key(k) if k.kind != KeyEventKind::Release => {
                        let ctrl_c = k.modifiers.contains(KeyModifiers::CONTROL) && k.code == KeyCode::Char('c');
                        if ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                            return Ok(());
                        }
                        self.key(k.code);
                        dirty = true;
                    }
                    Event::Resize(..) => dirty = true,
                    _ => {}
                }
            } else {
                stalls.note((Instant::now() - t0).saturating_sub(READ_EVERY).as_nanos() as u64);
            }
            if last_read.elapsed() >= READ_EVERY {
                self.source.read(&mut self.model, last_read.elapsed().as_secs_f64());
                last_read = Instant::now();
            }
            if dirty || last_draw.is_none_or(|t| t.elapsed() >= self.redraw) {
                self.draw(term, &stalls)?;
                last_draw = Some(Instant::now());
            }
        }
        Ok(())
    }

    fn key(&mut self, code: KeyCode) {
        match code {
            KeyCode::Tab => self.view.pane = self.view.pane.next(),
            KeyCode::Char(c @ '1'..='4') => self.view.pane = Pane::ALL[(c as u8 - b'1') as usize],
            _ => {}
        }
        match &mut self.source {
            Source::Live(_) => {
                if matches!(code, KeyCode::Char(' ') | KeyCode::Char('p')) {
                    self.view.paused = !self.view.paused;
                    self.frozen = self.view.paused.then(|| self.model.clone());
                }
            }
            Source::File { player, .. } => {
                let m = &mut self.model;
                match code {
                    KeyCode::Char(' ') | KeyCode::Char('p') => player.playing = !player.playing,
                    KeyCode::Left => player.seek(-1.0, m),
                    KeyCode::Right => player.seek(1.0, m),
                    KeyCode::PageUp => player.seek(-10.0, m),
                    KeyCode::PageDown => player.seek(10.0, m),
                    KeyCode::Home => player.go_to(0.0, m),
                    KeyCode::End => player.go_to(f64::INFINITY, m),
                    KeyCode::Char('+') | KeyCode::Char('=') => player.faster(),
                    KeyCode::Char('-') => player.slower(),
                    _ => {}
                }
                self.view.paused = !player.playing;
            }
        }
    }
}

#[cfg(test)]
mod tests;
