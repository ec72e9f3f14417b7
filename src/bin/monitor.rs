fn main() -> std::process::ExitCode {
    monitor::main()
}
