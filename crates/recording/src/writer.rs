//! Writing a recording: raw channels for every service, JSON channels added by the caller,
//! metadata records, and chunks handed to the OS often enough that a killed recorder loses at
//! most the last chunk (see [`Writer::flush`]).

use crate::wire::{Msg, SERVICES};
use crate::{raw_topic, PROFILE, RAW_MESSAGE_ENCODING, RAW_SCHEMA_ENCODING};
use anyhow::{anyhow, Context, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// An MCAP file being written.
pub struct Writer {
    w: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    /// Raw channel id per entry of [`SERVICES`].
    raw: [u16; SERVICES.len()],
    /// Next MCAP sequence number per channel id.
    sequence: BTreeMap<u16, u32>,
}

/// A JSON channel's id (from [`Writer::add_json_channel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelId(pub u16);

impl Writer {
    /// Create `path` (replacing it) with the raw channel of every service.
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let opts = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(format!("armctl {}", env!("CARGO_PKG_VERSION")))
            .compression(None);
        let mut w = opts
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let layouts = msgs::layout::all();
        let mut raw = [0u16; SERVICES.len()];
        for (i, (service, type_name)) in SERVICES.iter().enumerate() {
            let layout = layouts.iter().find(|l| l.type_name == *type_name);
            let schema = raw_schema(type_name, layout);
            let sid = w
                .add_schema(type_name, RAW_SCHEMA_ENCODING, schema.as_bytes())
                .map_err(|e| anyhow!("{}: {e}", path.display()))?;
            let mut meta = BTreeMap::new();
            meta.insert("service".to_string(), service.to_string());
            raw[i] = w
                .add_channel(sid, &raw_topic(service), RAW_MESSAGE_ENCODING, &meta)
                .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        }
        Ok(Self {
            w,
            path: path.to_path_buf(),
            raw,
            sequence: BTreeMap::new(),
        })
    }

    fn err(&self, e: mcap::McapError) -> anyhow::Error {
        anyhow!("{}: {e}", self.path.display())
    }

    fn next_seq(&mut self, ch: u16) -> u32 {
        let s = self.sequence.entry(ch).or_insert(0);
        let v = *s;
        *s = s.wrapping_add(1);
        v
    }

    /// One wire message on its raw channel (publish time = its stamp).
    pub fn write_raw(&mut self, m: &Msg) -> Result<()> {
        let ch = self.raw[m.wire.service_index()];
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: self.next_seq(ch),
            log_time: m.log_time_ns,
            publish_time: m.wire.stamp_ns(),
        };
        self.w
            .write_to_known_channel(&header, m.wire.bytes())
            .map_err(|e| self.err(e))
    }

    /// A JSON channel: `schema` is its JSON Schema (draft 2020-12 text), `schema_name` names it.
    pub fn add_json_channel(&mut self, topic: &str, schema_name: &str, schema: &str) -> Result<ChannelId> {
        let sid = self
            .w
            .add_schema(schema_name, "jsonschema", schema.as_bytes())
            .map_err(|e| self.err(e))?;
        let id = self
            .w
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        Ok(ChannelId(id))
    }

    /// One JSON message (`json`: its UTF-8 text) on a channel from [`Self::add_json_channel`].
    pub fn write_json(&mut self, ch: ChannelId, log_time_ns: u64, publish_time_ns: u64, json: &[u8]) -> Result<()> {
        let header = mcap::records::MessageHeader {
            channel_id: ch.0,
            sequence: self.next_seq(ch.0),
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.w.write_to_known_channel(&header, json).map_err(|e| self.err(e))
    }

    /// A metadata record (name -> string map), e.g. the scenario's text.
    pub fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        let m = mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries,
        };
        self.w.write_metadata(&m).map_err(|e| self.err(e))
    }

    /// End the current chunk and hand everything to the OS (a `kill -9` of the recorder after
    /// this loses nothing written before it).
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| self.err(e))
    }

    /// Write the summary section and footer, and close the file.
    pub fn finish(mut self) -> Result<()> {
        self.w.finish().map_err(|e| self.err(e))?;
        let file = self
            .w
            .into_inner()
            .into_inner()
            .map_err(|e| anyhow!("{}: {}", self.path.display(), e.error()))?;
        file.sync_all().ok();
        Ok(())
    }
}

/// The raw schema: the wire type's layout, so a reader in another language can decode it.
fn raw_schema(type_name: &str, layout: Option<&msgs::layout::TypeLayout>) -> String {
    let fields: Vec<serde_json::Value> = layout
        .map(|l| {
            l.fields
                .iter()
                .map(|f| serde_json::json!({"name": f.name, "offset": f.offset, "size": f.size, "type": f.elem, "len": f.len}))
                .collect()
        })
        .unwrap_or_default();
    serde_json::json!({
        "type_name": type_name,
        "wire_version": msgs::WIRE_VERSION,
        "byte_order": "little",
        "size": layout.map(|l| l.size),
        "fields": fields,
        "doc": "the #[repr(C)] bytes of the armctl wire type, docs/WIRE.md",
    })
    .to_string()
}
