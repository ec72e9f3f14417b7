fn main() -> std::process::ExitCode {
    udp_bridge::bridge::main_with(std::env::args_os())
}
