fn main() -> std::process::ExitCode {
    bridge_skeleton::main()
}
