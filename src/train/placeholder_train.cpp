// placeholder, replaced by the train implementation
namespace pvm { void train_placeholder() {} }
