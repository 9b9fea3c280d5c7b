//! A process that makes iceoryx2 debris for the tests: it creates a node,
//! a publish-subscribe service with a publisher and a subscriber, and an
//! event service, under iceoryx2's default prefix (`debris default`) or
//! under fleet `ID`'s own prefix (`debris ID`), says `ready`, and waits to
//! be killed. Killed with SIGKILL, it leaves what a crashed fleet process
//! leaves: a dead node and every segment and file of its ports.

use iceoryx2::prelude::*;
use std::io::Write;

fn main() {
    let which = std::env::args().nth(1).expect("usage: debris default|FLEET_ID");
    let config = match which.as_str() {
        "default" => iceoryx2::config::Config::default(),
        fleet => fleet_core::channels::config(fleet).expect("a valid fleet id"),
    };
    let node = NodeBuilder::new()
        .name(&"debris".try_into().expect("a node name"))
        .config(&config)
        .create::<ipc::Service>()
        .expect("create the node");
    let name = format!("debris/{}", std::process::id());
    let service = node
        .service_builder(&name.as_str().try_into().expect("a service name"))
        .publish_subscribe::<u64>()
        .open_or_create()
        .expect("create the service");
    let publisher = service.publisher_builder().create().expect("a publisher");
    let subscriber = service.subscriber_builder().create().expect("a subscriber");
    publisher.send_copy(7).expect("send");
    let event = node
        .service_builder(&format!("{name}/event").as_str().try_into().expect("a service name"))
        .event()
        .open_or_create()
        .expect("create the event service");
    let listener = event.listener_builder().create().expect("a listener");
    let notifier = event.notifier_builder().create().expect("a notifier");
    println!("ready");
    std::io::stdout().flush().expect("flush");
    loop {
        std::thread::sleep(std::time::Duration::from_secs(3600));
        let _ = (&subscriber, &listener, &notifier);
    }
}
