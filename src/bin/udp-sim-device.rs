fn main() -> std::process::ExitCode {
    udp_bridge::device::main_with(std::env::args_os())
}
