/// The loop thread's pre-sized pool: after start-up it never calls the system allocator for
/// small blocks (iceoryx2 takes one per published sample). See transport::rt_alloc.
#[global_allocator]
static GLOBAL: transport::rt_alloc::RtAlloc = transport::rt_alloc::RtAlloc;

fn main() -> std::process::ExitCode {
    controller_node::main()
}
