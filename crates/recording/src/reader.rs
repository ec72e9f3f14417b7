//! Reading a recording, whole or cut short (a recorder killed before it wrote the footer: every
//! complete chunk is read, the torn tail is dropped and reported).

use crate::wire::{Msg, Wire};
use crate::RAW_MESSAGE_ENCODING;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// A JSON channel message.
#[derive(Debug, Clone)]
pub struct JsonMsg {
    pub topic: String,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub json: Vec<u8>,
}

/// One channel of a file.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub schema: Vec<u8>,
    pub messages: u64,
}

/// What a file holds.
#[derive(Debug, Default)]
pub struct Recording {
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Every raw wire message, in file order.
    pub messages: Vec<Msg>,
    /// Every JSON channel message, in file order.
    pub json: Vec<JsonMsg>,
    pub channels: Vec<ChannelInfo>,
    /// False when the file ends before its footer (the recorder did not finish it); `torn`
    /// then says why reading stopped.
    pub complete: bool,
    pub torn: Option<String>,
}

impl Recording {
    /// The raw messages of one service, in order.
    pub fn of<'a>(&'a self, service: &'a str) -> impl Iterator<Item = &'a Msg> + 'a {
        self.messages.iter().filter(move |m| m.wire.service() == service)
    }
    /// A metadata entry.
    pub fn meta(&self, record: &str, key: &str) -> Option<&str> {
        self.metadata.get(record)?.get(key).map(String::as_str)
    }
}

/// Read `path`.
pub fn read(path: &Path) -> Result<Recording> {
    let buf = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    read_bytes(&buf).with_context(|| format!("{}", path.display()))
}

/// Read a recording from memory.
pub fn read_bytes(buf: &[u8]) -> Result<Recording> {
    use mcap::records::Record;
    let mut rec = Recording::default();
    let records = mcap::read::ChunkFlattener::new_with_options(buf, mcap::read::Options::IgnoreEndMagic.into())
        .map_err(|e| anyhow::anyhow!("not an MCAP file: {e}"))?;
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    // channel id -> index into rec.channels
    let mut channels: BTreeMap<u16, usize> = BTreeMap::new();
    for r in records {
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                rec.torn = Some(e.to_string());
                break;
            }
        };
        match r {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (name, enc, data) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.insert(c.id, rec.channels.len());
                rec.channels.push(ChannelInfo {
                    topic: c.topic,
                    schema_name: name,
                    schema_encoding: enc,
                    message_encoding: c.message_encoding,
                    schema: data,
                    messages: 0,
                });
            }
            Record::Message { header, data } => {
                let Some(&i) = channels.get(&header.channel_id) else {
                    continue;
                };
                let ch = &mut rec.channels[i];
                ch.messages += 1;
                if ch.message_encoding == RAW_MESSAGE_ENCODING {
                    if let Some(wire) = Wire::decode(&ch.schema_name, &data) {
                        rec.messages.push(Msg {
                            log_time_ns: header.log_time,
                            wire,
                        });
                    }
                } else if ch.message_encoding == "json" {
                    rec.json.push(JsonMsg {
                        topic: ch.topic.clone(),
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        json: data.into_owned(),
                    });
                }
            }
            Record::Metadata(m) => {
                rec.metadata.insert(m.name, m.metadata);
            }
            Record::Footer(_) => rec.complete = true,
            _ => {}
        }
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Writer;

    fn tmp(tag: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("armctl-recording-{tag}-{}.mcap", std::process::id()))
    }

    fn js(seq: u64) -> Msg {
        let mut q = [0.0; msgs::MAX_DOF];
        q[0] = 0.001 * seq as f64;
        let m = msgs::JointState {
            seq,
            stamp_ns: 1_000_000 * seq,
            dof: 2,
            q,
            ..Default::default()
        };
        Msg {
            log_time_ns: 1_000_000 * seq + 5_000,
            wire: Wire::JointState(m),
        }
    }

    #[test]
    fn a_finished_file_reads_back_every_message_and_its_metadata() {
        let p = tmp("whole");
        let mut w = Writer::create(&p).unwrap();
        let mut meta = BTreeMap::new();
        meta.insert("text".to_string(), "[run]\nrate_hz = 1000\n".to_string());
        w.metadata("scenario", meta).unwrap();
        let ch = w.add_json_channel("/joint_state", "armctl.JointState", "{}").unwrap();
        for k in 0..1000 {
            w.write_raw(&js(k)).unwrap();
            w.write_json(ch, k, k, b"{\"seq\":1}").unwrap();
        }
        w.finish().unwrap();
        let r = read(&p).unwrap();
        assert!(r.complete && r.torn.is_none());
        assert_eq!(r.messages.len(), 1000);
        assert_eq!(r.json.len(), 1000);
        assert_eq!(r.messages[999], js(999));
        assert_eq!(r.meta("scenario", "text"), Some("[run]\nrate_hz = 1000\n"));
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn a_file_cut_short_reads_up_to_its_last_whole_chunk() {
        let p = tmp("torn");
        let mut w = Writer::create(&p).unwrap();
        for k in 0..500 {
            w.write_raw(&js(k)).unwrap();
        }
        w.flush().unwrap();
        for k in 500..600 {
            w.write_raw(&js(k)).unwrap();
        }
        w.flush().unwrap();
        // Like a kill -9 after the flushes: no summary, no footer; and a torn last chunk.
        std::mem::forget(w);
        let mut bytes = std::fs::read(&p).unwrap();
        let whole = read_bytes(&bytes).unwrap();
        assert!(!whole.complete);
        assert_eq!(whole.messages.len(), 600);
        // Into the second chunk (100 messages of 192 bytes, then their index).
        bytes.truncate(bytes.len() - 10_000);
        let cut = read_bytes(&bytes).unwrap();
        // Every whole chunk, and of the torn one at most its whole messages: never a part of one.
        let n = cut.messages.len();
        assert!(
            (500..600).contains(&n),
            "{n} messages from a file cut in its second chunk"
        );
        for (k, m) in cut.messages.iter().enumerate() {
            assert_eq!(*m, js(k as u64));
        }
        assert!(cut.torn.is_some());
        std::fs::remove_file(&p).ok();
    }
}
