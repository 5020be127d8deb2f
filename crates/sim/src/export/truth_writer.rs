//! The truth file written one frame at a time ([`TruthWriter`] for RON, [`TruthJsonWriter`] for
//! JSON), in the bytes of the in-memory writers, holding no frame.

use std::io::{self, Write};

use ron::ser::PrettyConfig;

use super::truth_file::{TruthFile, TruthFrame};

/// Writes `truth.ron` one frame at a time, in exactly the text of [`TruthFile::to_ron`] for
/// the same header and frames, holding no frame.
///
/// The text around the frames (everything before the first and after the last) is what
/// `ron`'s pretty serializer writes for the header with one placeholder frame, split at that
/// frame; each frame is `ron`'s pretty text of the frame alone, indented to the list's depth
/// (two levels) and followed by `,` and a new line, which is how the serializer writes every
/// element of a list of structs. [`TruthWriter::new`] checks this against the serializer
/// (the header with one and with two placeholder frames) and refuses to start if `ron` lays
/// the list out otherwise.
#[derive(Debug)]
pub struct TruthWriter<W: Write> {
    out: W,
    /// The header, for the text of a file without frames.
    header: TruthFile,
    before: String,
    after: String,
    config: PrettyConfig,
    frames: u64,
    text: String,
}

/// The frame the streaming writers lay a file out with.
const PLACEHOLDER: TruthFrame = TruthFrame {
    frame_id: 0,
    camera_true: (1.0, 0.0, 0.0, 0.0),
    camera_ideal: (1.0, 0.0, 0.0, 0.0),
};

/// The text before and after the frames, as `serialize` writes `header` (whose frames are
/// left empty): the file with one [`PLACEHOLDER`] frame is `before + element + after`, checked
/// against the file with two, `before + element + separator + element + after`.
fn around_frames(
    header: &mut TruthFile,
    element: &str,
    separator: &str,
    format: &str,
    serialize: impl Fn(&TruthFile) -> io::Result<String>,
) -> io::Result<(String, String)> {
    header.frames = vec![PLACEHOLDER];
    let one = serialize(header)?;
    header.frames = vec![PLACEHOLDER; 2];
    let two = serialize(header)?;
    header.frames = Vec::new();
    let at = one
        .find(element)
        .filter(|&at| {
            let (before, after) = (&one[..at], &one[at + element.len()..]);
            two == format!("{before}{element}{separator}{element}{after}")
        })
        .ok_or_else(|| {
            io::Error::other(format!(
                "{format} lays out the list of truth frames differently than expected; \
                 the truth cannot be streamed"
            ))
        })?;
    Ok((one[..at].to_owned(), one[at + element.len()..].to_owned()))
}

fn ron_error(e: ron::Error) -> io::Error {
    io::Error::other(format!("writing the truth as RON: {e}"))
}

/// The pretty text of one frame as an element of `TruthFile::frames`.
fn frame_text(frame: &TruthFrame, config: &PrettyConfig, out: &mut String) -> io::Result<()> {
    let alone = ron::ser::to_string_pretty(frame, config.clone()).map_err(ron_error)?;
    let indent = config.indentor.repeat(2);
    for (k, line) in alone.split(config.new_line.as_ref()).enumerate() {
        if k > 0 {
            out.push_str(&config.new_line);
        }
        out.push_str(&indent);
        out.push_str(line);
    }
    out.push(',');
    out.push_str(&config.new_line);
    Ok(())
}

impl<W: Write> TruthWriter<W> {
    /// Starts a truth file with `header` (its frames are ignored). Nothing is written before
    /// the first frame.
    pub fn new(out: W, mut header: TruthFile) -> io::Result<Self> {
        let config = PrettyConfig::default();
        let mut element = String::new();
        frame_text(&PLACEHOLDER, &config, &mut element)?;
        let (before, after) = around_frames(&mut header, &element, "", "ron", |h| {
            ron::ser::to_string_pretty(h, config.clone()).map_err(ron_error)
        })?;
        Ok(Self {
            out,
            before,
            after,
            header,
            config,
            frames: 0,
            text: String::new(),
        })
    }

    /// Writes one frame.
    pub fn push(&mut self, frame: &TruthFrame) -> io::Result<()> {
        self.text.clear();
        if self.frames == 0 {
            self.text.push_str(&self.before);
        }
        frame_text(frame, &self.config, &mut self.text)?;
        self.out.write_all(self.text.as_bytes())?;
        self.frames += 1;
        Ok(())
    }

    /// The frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Writes the end of the file, flushes the output and hands it back.
    pub fn finish(mut self) -> io::Result<W> {
        if self.frames == 0 {
            let text =
                ron::ser::to_string_pretty(&self.header, self.config.clone()).map_err(ron_error)?;
            self.out.write_all(text.as_bytes())?;
        } else {
            self.out.write_all(self.after.as_bytes())?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Writes `truth.json` one frame at a time, in exactly the text of [`TruthFile::to_json`] for
/// the same header and frames, holding no frame.
///
/// As [`TruthWriter`]: the text around the frames is serde_json's pretty text of the header with
/// one placeholder frame, split at that frame; each frame is its pretty text alone indented two
/// levels, preceded by a new line (and by `,` after the first). [`TruthJsonWriter::new`] checks
/// this against the serializer with one and two placeholder frames.
#[derive(Debug)]
pub struct TruthJsonWriter<W: Write> {
    out: W,
    header: TruthFile,
    before: String,
    after: String,
    frames: u64,
    text: String,
}

/// The JSON pretty text of one frame as an element of `frames`: a new line, then the frame's
/// lines indented by two levels (four spaces).
fn frame_json(frame: &TruthFrame, out: &mut String) -> io::Result<()> {
    let alone = serde_json::to_string_pretty(frame).map_err(io::Error::other)?;
    for line in alone.split('\n') {
        out.push('\n');
        out.push_str("    ");
        out.push_str(line);
    }
    Ok(())
}

impl<W: Write> TruthJsonWriter<W> {
    /// Starts a truth file with `header` (its frames are ignored). Nothing is written before
    /// the first frame.
    pub fn new(out: W, mut header: TruthFile) -> io::Result<Self> {
        let mut element = String::new();
        frame_json(&PLACEHOLDER, &mut element)?;
        let (before, after) = around_frames(&mut header, &element, ",", "serde_json", |h| {
            serde_json::to_string_pretty(h)
                .map(|t| t + "\n")
                .map_err(io::Error::other)
        })?;
        Ok(Self {
            out,
            before,
            after,
            header,
            frames: 0,
            text: String::new(),
        })
    }

    /// Writes one frame.
    pub fn push(&mut self, frame: &TruthFrame) -> io::Result<()> {
        self.text.clear();
        if self.frames == 0 {
            self.text.push_str(&self.before);
        } else {
            self.text.push(',');
        }
        frame_json(frame, &mut self.text)?;
        self.out.write_all(self.text.as_bytes())?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the end of the file, flushes the output and hands it back.
    pub fn finish(mut self) -> io::Result<W> {
        if self.frames == 0 {
            self.out.write_all(self.header.to_json().as_bytes())?;
        } else {
            self.out.write_all(self.after.as_bytes())?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}
