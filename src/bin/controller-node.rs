fn main() -> std::process::ExitCode {
    controller_node::main()
}
