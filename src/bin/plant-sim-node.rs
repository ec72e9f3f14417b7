fn main() -> std::process::ExitCode {
    plant_sim_node::main()
}
