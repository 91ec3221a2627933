import torch
from torch import nn

from framework.nets import EnsembleBlockHeads, EnsembleInputLinear, EnsembleLinear, EnsembleMLP


def test_ensemble_mlp_equals_a_loop_of_plain_modules_with_the_same_weights():
    torch.manual_seed(0)
    members, B, d_in, d_out = 3, 5, 4, 2
    net = EnsembleMLP(members, d_in, d_out, hidden=8, layers=2, layer_norm=True)
    with torch.no_grad():  # generic LayerNorm parameters, so a member mix-up would show
        for p in net.parameters():
            p.add_(0.1 * torch.randn_like(p))
    x = torch.randn(members, B, d_in)
    out = net(x)
    linears = [m for m in net.net if isinstance(m, EnsembleLinear)]
    norms = [m for m in net.net if m.__class__.__name__ == "EnsembleLayerNorm"]
    for k in range(members):
        h = x[k]
        for j, lin in enumerate(linears):
            ref = nn.Linear(lin.weight.shape[1], lin.weight.shape[2])
            with torch.no_grad():
                ref.weight.copy_(lin.weight[k].T)
                ref.bias.copy_(lin.bias[k, 0])
            h = ref(h)
            if j < len(norms):
                ln = nn.LayerNorm(h.shape[-1])
                with torch.no_grad():
                    ln.weight.copy_(norms[j].weight[k, 0])
                    ln.bias.copy_(norms[j].bias[k, 0])
                h = torch.relu(ln(h))
        assert torch.allclose(out[k], h, atol=1e-6)


def test_members_are_initialised_independently_and_shared_input_broadcasts():
    torch.manual_seed(0)
    net = EnsembleMLP(4, 3, 2, hidden=16, layers=3, layer_norm=False)
    assert len([m for m in net.net if isinstance(m, nn.LayerNorm) or "Norm" in type(m).__name__]) == 0
    w = net.net[0].weight
    assert not torch.allclose(w[0], w[1])
    x = torch.randn(7, 3)
    assert torch.allclose(net(x), net(x.expand(4, 7, 3)))


def test_input_linear_equals_a_linear_per_member_on_its_masked_concatenation():
    torch.manual_seed(0)
    M, B, P, F, O = 4, 5, 2, 3, 6
    mask = torch.tensor([[1, 0, 1], [0, 0, 0], [1, 1, 1], [0, 1, 0]], dtype=torch.bool)
    layer = EnsembleInputLinear(M, O, member_features=P, shared_features=F, shared_mask=mask)
    x, u = torch.randn(M, B, P), torch.randn(B, F)
    out = layer(member=x, shared=u)
    assert out.shape == (M, B, O)
    for m in range(M):
        w = torch.cat([layer.member_weight[m], layer.shared_weight[m]])  # the member's own map
        expected = torch.cat([x[m], u * mask[m].float()], -1) @ w + layer.bias[m]
        assert torch.allclose(out[m], expected, atol=1e-6)
        assert torch.allclose(torch.cat([x[m], u], -1) @ layer.member_rows(m) + layer.bias[m], expected, atol=1e-6)
    out.square().sum().backward()
    grad = layer.shared_weight.grad  # [M, F, O]: zero exactly where a member may not read the feature
    assert torch.equal(grad.abs().sum(-1) > 0, mask)


def test_input_linear_with_a_mask_per_output_and_no_bias():
    # Output column o of member m reads shared feature f only where mask[m, f, o]: the torso_heads
    # critic's context layer, where head i's columns read a_{C_i}.
    torch.manual_seed(0)
    M, B, F, O = 2, 4, 3, 5
    mask = torch.rand(M, F, O) > 0.5
    layer = EnsembleInputLinear(M, O, shared_features=F, shared_mask=mask, bias=False)
    assert layer.bias is None
    u = torch.randn(B, F)
    out = layer(shared=u)
    for m in range(M):
        for o in range(O):
            expected = (u * mask[m, :, o].float()) @ layer.shared_weight[m, :, o]
            assert torch.allclose(out[m, :, o], expected, atol=1e-6)
    out.square().sum().backward()
    assert torch.equal(layer.shared_weight.grad != 0, mask)


def test_block_heads_equal_one_linear_per_head_on_its_own_units():
    torch.manual_seed(0)
    M, B, H, W, O = 2, 5, 3, 4, 2
    heads = EnsembleBlockHeads(M, H, W, O)
    x = torch.randn(M, B, H * W, requires_grad=True)
    out = heads(x)
    assert out.shape == (M, B, H * O)
    block = heads.block_diagonal_weight()
    for m in range(M):
        for h in range(H):
            own = slice(h * W, (h + 1) * W)
            expected = torch.relu(x[m, :, own]) @ heads.weight[m, h] + heads.bias[m, 0, h * O:(h + 1) * O]
            assert torch.allclose(out[m, :, h * O:(h + 1) * O], expected, atol=1e-6)
            off_block = torch.ones(H * W, dtype=torch.bool)
            off_block[own] = False
            assert not block[m, off_block, h * O:(h + 1) * O].any()  # no other head's units reach head h
    # Head h's outputs move only its own units' inputs.
    (g,) = torch.autograd.grad(out[..., :O].sum(), x)
    assert g[..., W:].abs().sum() == 0 and g[..., :W].abs().sum() > 0


def test_layer_norm_gives_bitwise_the_numbers_of_torchs_unscaled_layer_norm_and_keeps_its_state_dict():
    import torch.nn.functional as F

    from framework.nets import EnsembleLayerNorm

    torch.manual_seed(0)
    norm = EnsembleLayerNorm(3, 64)
    with torch.no_grad():
        norm.weight.normal_()
        norm.bias.normal_()
    assert set(norm.state_dict()) == {"weight", "bias"}  # the unit scale and zero shift are constants
    for scale, shift in [(1.0, 0.0), (1e-3, 5.0), (1e3, -2.0)]:
        x = (torch.randn(3, 50, 64) * scale + shift).requires_grad_()
        grad = torch.randn(3, 50, 64)
        ours = norm(x)
        plain = torch.addcmul(norm.bias, F.layer_norm(x, (64,), eps=norm.eps), norm.weight)  # no affine in layer_norm
        assert torch.equal(ours, plain)
        for a, b in zip(torch.autograd.grad(ours, (x, norm.weight, norm.bias), grad),
                        torch.autograd.grad(plain, (x, norm.weight, norm.bias), grad)):
            assert torch.equal(a, b)


def test_in_place_relu_gives_bitwise_the_gradients_of_an_out_of_place_one():
    torch.manual_seed(0)
    mlp = EnsembleMLP(2, 5, 3, 16, 2, layer_norm=True)
    assert all(block.inplace for block in mlp.net if isinstance(block, nn.ReLU))
    x = torch.randn(2, 8, 5)
    in_place = torch.autograd.grad(mlp(x).square().sum(), list(mlp.parameters()))
    for block in mlp.net:
        if isinstance(block, nn.ReLU):
            block.inplace = False
    out_of_place = torch.autograd.grad(mlp(x).square().sum(), list(mlp.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(in_place, out_of_place))
