//! Prints every message of an MCAP file, one line each (log time, publish
//! time, sequence, topic, schema, size and a hash of the bytes): what
//! `scripts/same-outputs.sh` compares run.mcap files by, since how a
//! recorder cuts its chunks changes the file's bytes but not its messages.
//!
//!   cargo run --release --example mcap_messages -- run.mcap

use std::hash::{DefaultHasher, Hash, Hasher};

fn main() {
    let path = std::env::args().nth(1).expect("usage: mcap_messages FILE");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    for message in mcap::MessageStream::new(&bytes).unwrap_or_else(|e| panic!("{path}: {e}")) {
        let m = message.unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut h = DefaultHasher::new();
        m.data.hash(&mut h);
        let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        println!(
            "{} {} {} {} {} {} {:016x}",
            m.log_time,
            m.publish_time,
            m.sequence,
            m.channel.topic,
            schema,
            m.data.len(),
            h.finish()
        );
    }
}
